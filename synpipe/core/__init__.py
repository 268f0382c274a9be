"""Pure numerical core: arrays in, arrays out; no I/O, no config, no printing."""
