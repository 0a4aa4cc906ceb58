"""Tools for testing doanet deployments (a bad link between routers)."""
