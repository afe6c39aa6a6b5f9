//! Object descriptions: legs, footprint, contacts and priors (filled by the scenario work).
