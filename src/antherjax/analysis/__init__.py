"""What the model predicts: the closed family (`branches`), equilibria, transitions,
bifurcation diagrams (`continuation`), batched sweeps, the stresses along the wall and the
opening threshold against the wall length (`stresses`, Figs S4/S5), the weight-lifting stiffness
(`stiffness`), phenotype verdicts (`phenotype`) and the whole anther — cross-sections along its
length (`profile`) and its opening front (`anther`). No plotting: `.plot()` methods import
`antherjax.plots` lazily, at call time."""
