"""The vehicle model both processes share: airframe constants, frames, Home-relative geodesy, the
per-step data types. Pure (no sockets, no process state), so ``sitl`` may import it."""
