"""Route planning on georeferenced cost maps: C-space, bidirectional RRT, reference route."""
