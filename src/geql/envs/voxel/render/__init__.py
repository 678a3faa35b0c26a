"""What the voxel agent sees: the camera, renderers, layers, views, sky light, textures, maps.

Modules import the numba kernels themselves; this package imports nothing, so the simulation
and the camera load without compiling the renderer.
"""
