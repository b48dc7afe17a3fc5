//! TensorBoard event files written and read by hand (TFRecord framing, the few `Event` fields
//! scalars and text need): the trainer writes them under rsl_rl's tags, the loop's report reads
//! the scalars back. One crate for both sides of the file, light enough for the loop.
pub mod reader;
pub mod writer;

pub use reader::{ReadError, Scalars, read_scalars};
pub use writer::{EventWriter, TbError};
