//! USD, split by what each part does: `names` (the identifier rules, the result's names),
//! `text` (the `.usda` syntax: the nesting guard, the UTF-8 escape), `read` (a layer's curves
//! into a groom), `write` (a groom into a layer), `update` (re-authoring a layer in place) and
//! `crate_guard` (the check of a `.usdc` file before `openusd` parses it). The public faces
//! are the formats: [`usda`] (text), [`usdc`] (binary crate files) and [`usdz`] (packages).

mod crate_guard;
mod names;
mod read;
mod text;
mod update;
mod write;

pub mod usda;
pub mod usdc;
pub mod usdz;
