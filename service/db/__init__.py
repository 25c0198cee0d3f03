"""Storage: the engine and its sessions, the ORM tables, migrations, session dependencies."""
