"""HTTP routers: planning, maps, operations, and the web page."""
