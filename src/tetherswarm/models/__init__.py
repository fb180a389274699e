"""Robot models: motion (turn then straight), sensing (distance and bearing), configuration."""
