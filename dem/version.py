"""The DEM engine's version, for reuse of finished runs (``compare.sweep``).

``ENGINE_VERSION`` names the numerical behaviour of the kernels, not the package release.
**Bump it whenever a change to dem/ (kernels, integration, contact law, build, insertion order,
round-off of a threaded path, ...) can change the trajectories a scene produces**, even by
round-off: ``compare.sweep`` keys finished runs by the scene *and* this string, so runs made
by an older engine are then run again instead of being silently reused. Changes that leave
every trajectory bit-identical (speed, I/O, messages) need no bump.
"""

ENGINE_VERSION = "2026.12.18-5"   # -5: flowing particles renumbered by height every 16th list build; -4: new list row order, shear-frame rebuild test; -3: bottom-up numbering
