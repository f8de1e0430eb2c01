"""Pipeline USD: the schema and its registration, the animation layer, the shot stage, head binding and mappings, the database prim, joints."""
