//! The allow-lists: every macro, attribute, derive, path root, module and function a reward
//! may name. What is not listed is rejected.
/// Macros a reward may call; their arguments are parsed and checked like any other code.
pub(super) const MACROS: &[&str] = &[
    "vec",
    "matches",
    "assert",
    "assert_eq",
    "assert_ne",
    "debug_assert",
    "debug_assert_eq",
    "debug_assert_ne",
    "panic",
    "unreachable",
];
/// Attributes a reward may carry (none of them changes linking or code generation).
pub(super) const ATTRIBUTES: &[&str] = &[
    "doc", "allow", "warn", "inline", "cold", "must_use", "derive",
];
/// Traits a reward may derive.
pub(super) const DERIVES: &[&str] = &[
    "Clone",
    "Copy",
    "Debug",
    "Default",
    "PartialEq",
    "PartialOrd",
    "Eq",
    "Ord",
    "Hash",
];
/// First segments a path may start with, besides the names the file itself defines or imports.
pub(super) const ROOTS: &[&str] = &[
    "std",
    "core",
    "anybipe_state",
    "f32",
    "f64",
    "i8",
    "i16",
    "i32",
    "i64",
    "i128",
    "isize",
    "u8",
    "u16",
    "u32",
    "u64",
    "u128",
    "usize",
    "bool",
    "char",
    "Self",
    "State",
    "Vec",
    "Option",
    "Result",
    "String",
    "Box",
    "Iterator",
    "IntoIterator",
    "DoubleEndedIterator",
    "ExactSizeIterator",
    "Default",
    "From",
    "Into",
    "Clone",
    "PartialEq",
    "PartialOrd",
    "Ord",
    "Some",
    "None",
    "Ok",
    "Err",
];
/// Modules of `std`/`core` a reward may use: maths, numbers, arrays, slices, iterators.
pub(super) const STD_MODULES: &[&str] = &[
    "f32",
    "f64",
    "i8",
    "i16",
    "i32",
    "i64",
    "i128",
    "isize",
    "u8",
    "u16",
    "u32",
    "u64",
    "u128",
    "usize",
    "cmp",
    "iter",
    "ops",
    "array",
    "slice",
    "num",
    "convert",
    "option",
    "result",
    "vec",
    "default",
    "clone",
    "primitive",
];
/// Functions of `std::mem` a reward may use (the rest can forget, zero or transmute).
pub(super) const MEM_FNS: &[&str] = &["swap", "replace", "take"];
/// Names that reach a crate's root. A `use` may not bind one of them, nor bind any name to one of
/// them (`use std as s;` would make `s::fs` invisible to the allow-list).
pub(super) const CRATE_ROOTS: &[&str] = &[
    "std",
    "core",
    "alloc",
    "anybipe_state",
    "proc_macro",
    "test",
];
/// Attributes that change linking or symbol export, named apart in the message.
pub(super) const LINKING: &[&str] = &[
    "no_mangle",
    "link",
    "link_name",
    "export_name",
    "link_section",
    "used",
];
