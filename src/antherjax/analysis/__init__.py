"""What the model predicts: the closed family (`branches`), equilibria, transitions,
bifurcation diagrams (`continuation`), batched sweeps, the stresses along the wall and the
opening threshold against the wall length (`stresses`, Figs S4/S5), the weight-lifting stiffness
(`stiffness`) and phenotype verdicts (`phenotype`). No plotting: `.plot()` methods import
`antherjax.plots` lazily, at call time."""
