//! Bake: the precomputed grid functions of a fabric under its sun positions.
