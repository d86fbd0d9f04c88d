//! The worker binary against a fake coordinator on loopback. One test
//! binary, one module per theme.

mod util;

mod failover;
mod protocol;
mod signals;
