//! Yarn optics: the BSSRDF of a yarn by a Monte Carlo photon random walk.
