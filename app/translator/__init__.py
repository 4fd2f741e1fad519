"""The translator: instruction + map + start node → plan."""
