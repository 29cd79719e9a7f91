"""The SQL store: ORM models, engine and sessions, migrations, and the API's repository."""
