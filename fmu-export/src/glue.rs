//! C ABI glue (in progress).

/// Emits every FMI 2.0 CS entry point for a model type.
#[macro_export]
macro_rules! export_fmu {
    ($model:ty) => {};
}
