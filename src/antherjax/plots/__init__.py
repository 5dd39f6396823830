"""Pictures: walls and bifurcation diagrams (`walls`), the paper's figures (`figures`), the
supplementary Figs S4 and S5 (`supplementary`), the phase diagram of phenotypes (`phase`),
fits, and films of the dehydration/rehydration paths (`animation`). The only subpackage that
imports matplotlib."""
