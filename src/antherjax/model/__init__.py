"""The physics, in jax.numpy only: parameters and their packing order (`params`), the rod's
constitutive closure, vector field and free arcs (`rod`), shared constants (`constants`) and the
cell-scale mechanics that map cell properties to the dimensionless groups (`cellscale`).
Imports nothing else from antherjax but `antherjax.errors`."""
