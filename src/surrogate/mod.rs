//! Neural surrogate of the augmented environment (paper section 4.2.1): MLP and Levenberg-Marquardt.
