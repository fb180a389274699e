"""Root pytest configuration: import tetherswarm first so its BLAS thread setting applies."""

import tetherswarm  # noqa: F401  (sets OPENBLAS_NUM_THREADS before numpy loads)
