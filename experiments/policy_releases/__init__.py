"""Previous releases of the classical policy's default (v2.3, v2.2) for paired comparisons; see README.md."""
