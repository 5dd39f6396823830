"""Pictures: walls and bifurcation diagrams (`walls`), the paper's figures (`figures`), the
supplementary Figs S4 and S5 (`supplementary`), the phase diagram of phenotypes (`phase`),
fits, films of the dehydration/rehydration paths (`animation`), and the whole anther in 3D
(`anther`). The only subpackage that imports matplotlib."""
