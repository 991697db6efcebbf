//! The observation: what the policy sees, as a fixed vector of bounded features.
//!
//! - [`layout`]: the table of every feature (name, offset, width, range, unit) per encoder
//!   version ([`LAYOUTS`]; each a prefix of the next), [`input_dim`], [`bounds`] and
//!   [`ENCODER_VERSION`], which every model blob records. `docs/spec.md` section 5
//!   renders it.
//! - [`encoder`]: the one encoder, [`encode`] / [`encode_into`], writing through the
//!   table.
//! - [`vector`]: [`Observation`] and its named accessors (per [`Role`]).
//!
//! Modules point one way: `layout` at the bottom, then `vector`, then `encoder`.

pub mod encoder;
pub mod layout;
pub mod vector;

pub use encoder::{encode, encode_into, range_readings_km};
pub use layout::{
    bounds, input_dim, layout, Feature, Group, Layout, Placed, Slot, Slots, Unit, ENCODER_VERSION,
    ENTITIES, ENTITY_DIM, ENTITY_JAM_SCALE_KM, ENTITY_POS_SCALE_KM, ENTITY_SLOTS, FLIGHT, GROUPS,
    JAMMER, LAYOUT, LAYOUTS, OBS_DIM, PASSAGES, PASSAGE_DIM, PASSAGE_SCALE_KM, RANGE_CAP_KM, RAYS,
    RECON, SEPARATION_SCALE_KM, SHARED, SPEED_SCALE_MPS, TARGET_DIST_SCALE_KM, UAV_BLOCK, V1_DIM,
    V2_DIM, V3_DIM,
};
pub use vector::{Observation, Role};
