"""Numerics: the diffrax integration of the rod (`numerics`), the forward-mode Newton root
finder (`newton`), implicit differentiation of roots (`implicit`), the shooting residuals of
each case (`shooting`), multiple shooting (`multishoot`) and a secant continuation helper
(`scan`). Imports `antherjax.model` only."""
