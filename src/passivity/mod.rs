//! Passivity toolkit (paper section 3 and 4): energy accounting, indices, Miller's alpha.
