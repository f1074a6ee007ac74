"""The scenarios shipped with gearfmu (TOML files; `gearfmu scenarios` lists them)."""
