//! ads-sim: truth simulator, sensor emulator and scorer for ads-gateway.
