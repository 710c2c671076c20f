"""``python -m pecm_jax.exact``: star states and wave tables (:func:`pecm_jax.exact.models.main`)."""

from .models import main

raise SystemExit(main())
