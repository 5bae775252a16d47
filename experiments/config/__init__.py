"""Configuration: YAML loading, validated schemas of case files, sweeps and tracking files."""
