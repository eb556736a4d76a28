//! Cropping (`voxcast_core::crop`): the box and the plane cut the ray segments, leaping stays
//! exact, the cut face is lit, bad crops are errors.
