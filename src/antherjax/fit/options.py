"""The `antherjax fit` command's options: each flag with its meaning and unit (the CLI's help
text; the parser is built by `antherjax.cli`)."""

from __future__ import annotations

#: The model parameters' flags (`--alpha`, ...) and what each means, with its unit: shared by
#: every command that takes parameters (`antherjax.cli.args.add_param_flags`).
PARAM_HELP = (
    ("alpha", "alpha = k-* L0*^2 / D*, stiffness ratio of the endothecium (> 0)"),
    ("beta", "beta = k+* / k-*, epidermis to endothecium stiffness (> 0)"),
    ("phi", "Phi = alpha beta h* / L0*, bilayer coupling (> 0)"),
    ("kappa0", "preferred curvature of the endothecium, in units of 1/L0*"),
    ("lambda-minus", "resting stretch lambda_minus of the endothecium (> 0)"),
    ("x0", "locule half-width, in units of L0* (0 < x0 < 1)"),
    ("theta0", "support angle between the locule base and the wall, in radians "
               "(0 < theta0 <= pi)"),
)
FORMULATION_HELP = "bilayer formulation of the wall (default: the preset's)"

FIT_HELP = "fit the model to a traced wall outline (CSV, ImageJ Results table or ROI)"
FIT_DESCRIPTION = (
    "Fit the wall model to a traced locule wall: the hydration lambda_plus (and any other "
    "freed parameter) with error bars, the configuration (case), outliers and whether the "
    "model describes the outline (adequate, warnings). Several files are fitted as a batch "
    "sharing one compiled program: a progress bar on stderr, one row per file (--out, "
    "--json), and a file that fails costs the others nothing. Exit status: 0, 3 if a fit did "
    "not converge, 2 if a file could not be read or fitted.")


def add_fit_arguments(parser, number, presets) -> None:
    """Add the fit command's arguments to `parser`; `number` parses a float, `presets` are the
    parameter sets' names."""
    parser.add_argument(
        "files", nargs="+", metavar="FILE",
        help="outline(s): x, y points in micrometres from the locule base to the wall tip "
        "(CSV with header x,y; tab- or semicolon-separated tables and decimal commas are read; "
        "ImageJ/Fiji Results tables with X, Y columns), or an ImageJ .roi/.zip (pixels: give "
        "--pixel-size). Several files: a batch, one row per file (see --out)")
    parser.add_argument(
        "--L0", type=number, default=None, metavar="UM",
        help="the wall's reference length L0 in micrometres: its length in the reference state, "
        "not the traced length (which is about lambda x L0). Default: the file's '# L0_um:' "
        "line. With --free ...,L0 it is the start value")
    parser.add_argument(
        "--free", default="lambda_plus", metavar="NAMES",
        help="parameters to fit, comma-separated, from lambda_plus (hydration), phi, beta, "
        "alpha, kappa0, lambda_minus, x0, theta0 and L0 (default: lambda_plus)")
    parser.add_argument(
        "--lambda-plus", type=number, default=None, metavar="STRETCH",
        help="hydration lambda_plus (dimensionless stretch of the epidermis): the start value "
        "if it is free (default: the best shape of the library), else its fixed value")
    parser.add_argument(
        "--cases", default="I,II,III", metavar="LIST",
        help="configurations to try, comma-separated: I (closed, the wall touching the symmetry "
        "line before its tip), II (closed, the tip touching it), III (open); the admissible "
        "best fit wins "
        "(default: I,II,III)")
    parser.add_argument(
        "--mirror", choices=("no", "yes", "auto"), default="no",
        help="no: walking from base to tip the symmetry line (stomium) is on the left; yes: the "
        "outline is of the mirror locule; auto: fit both, keep the better (default: no)")
    parser.add_argument(
        "--loss", choices=("cauchy", "soft_l1", "huber", "linear"), default="cauchy",
        help="misfit of the point-to-wall distances: cauchy (default; robust, mis-clicks lose "
        "their influence), soft_l1 or huber (bounded influence), linear (plain least squares)")
    parser.add_argument("--pixel-size", type=number, default=None, metavar="UM_PER_PX",
                        help="micrometres per pixel (ROI files, CSV with '# units: px', or an "
                        "ImageJ Results table in pixels)")
    parser.add_argument("--plot", default=None, metavar="PNG",
                        help="write a PNG: the outline over the fitted wall (base, tip and "
                        "outliers marked) and the residuals (um) along the wall. Several files: "
                        "a folder, one FILE-STEM.png per fitted file")
    parser.add_argument("--preset", choices=presets, default="lily",
                        help="parameter set giving the fixed values of what is not free and the "
                        "start values of what is (default: lily)")
    for flag, text in PARAM_HELP:
        parser.add_argument(f"--{flag}", type=number, default=None,
                            help=f"{text}; overrides the preset")
    parser.add_argument("--formulation", choices=("thin", "offset"), default=None,
                        help=FORMULATION_HELP)
    parser.add_argument("--json", action="store_true",
                        help="print one JSON object (params with value and stderr, case, rms, "
                        "outliers, adequate, warnings, ...); several files: a JSON list, "
                        "one object per file ('file', and 'error' where it failed)")
    parser.add_argument("--out", default=None, metavar="CSV",
                        help="write one row per file to this CSV (file, case, each free "
                        "parameter and its _stderr, L0_um, rms_um, n_points, n_outliers, "
                        "converged, adequate, stable, warnings, error, time_s), each row as "
                        "soon as it is fitted. A file that cannot be read or fitted gets its "
                        "row with 'error' filled; the exit status is then 2, after all rows")
