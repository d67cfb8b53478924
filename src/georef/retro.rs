//! Retroreflector sightings (in progress).
