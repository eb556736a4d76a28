//! The service's tests, one binary with a module per area: every endpoint through
//! `tower::ServiceExt::oneshot`, and a real socket on 127.0.0.1 with concurrent clients.

mod address_space;
mod budgets;
mod cli;
mod common;
mod dicom;
mod dicomweb;
mod errors;
mod fairness;
mod limits;
mod load;
mod meta;
mod modes;
mod openapi;
mod orientation;
mod quality;
mod registry;
mod render;
mod routing;
mod scale;
mod slices;
mod slow_clients;
mod socket;
mod sources;
mod statuses;
mod store;
mod store_healing;
mod store_identity;
mod upload;
mod volumes;
mod zarr;
