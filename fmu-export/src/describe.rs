//! Builds the `modelDescription.xml` of a model from its declaration (in progress).

use crate::FmuModel;
use model_description::ModelDescription;

/// The model description of `M`.
pub fn describe<M: FmuModel>() -> ModelDescription {
    todo!()
}

/// The GUID of `M`'s description.
pub fn guid_of<M: FmuModel>() -> String {
    todo!()
}
