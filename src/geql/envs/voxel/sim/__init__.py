"""The voxel world's simulation: blocks, terrain, physics, creatures, weather, occupancy."""
