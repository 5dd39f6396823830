"""Pictures: walls and bifurcation diagrams (`walls`), the paper's figures (`figures`), the
phase diagram, fits, and films of the dehydration/rehydration paths (`animation`). The only
subpackage that imports matplotlib."""
