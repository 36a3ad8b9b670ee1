//! FMU states: fmi2Get/Set/FreeFMUstate (a boxed snapshot of model and clock, owned by
//! the instance; the handle is its address, compared and never followed, so a foreign or
//! freed pointer is refused) and their serialized form (magic + model identifier + GUID
//! + postcard + CRC-32: a state is restored only into the FMU, GUID and all, that wrote it).

use fmi2_sys::*;

use crate::model::{Accessor, FmuModel, Role};

use super::cosim::Clock;
use super::instance::{Instance, c_out, c_slice, c_slice_mut, check_range, guard};
use super::state::{Call, State};

/// What an FMU state handle points to.
#[derive(Clone, serde::Serialize, serde::Deserialize)]
pub(super) struct Snapshot<M> {
    pub(super) model: M,
    pub(super) clock: Clock,
    pub(super) start_time: f64,
    pub(super) initialized: bool,
}

/// Format tag of a serialized state (`properS3`: with the GUID; `properS2` had a checksum
/// but no GUID, `properS1` neither).
pub(super) const SNAPSHOT_MAGIC: &[u8; 8] = b"properS3";

/// The handle of a snapshot: its address (the host only passes it back).
fn handle<M>(s: &Snapshot<M>) -> fmi2FMUstate {
    std::ptr::from_ref(s).cast_mut().cast()
}

impl<M: FmuModel> Instance<M> {
    fn snapshot(&self) -> Snapshot<M> {
        Snapshot {
            model: self.model.clone(),
            clock: self.clock,
            start_time: self.start_time,
            initialized: self.state != State::Instantiated
                && self.state != State::InitializationMode,
        }
    }

    fn restore(&mut self, s: &Snapshot<M>) {
        self.model = s.model.clone();
        self.clock = s.clock;
        self.start_time = s.start_time;
        self.outputs_stale = true;
        if s.initialized {
            self.state = State::StepComplete;
        }
    }

    /// Index in `snapshots` of the state whose handle is `p`.
    fn known_snapshot(&mut self, p: fmi2FMUstate, function: &str) -> Result<usize, fmi2Status> {
        match self.snapshots.iter().position(|s| handle(s) == p) {
            Some(i) => Ok(i),
            None => Err(self.fail(
                fmi2Status::fmi2Error,
                &format!(
                    "{function}: FMUstate {p:p} was not created by this instance or was freed"
                ),
            )),
        }
    }

    /// Stores `snapshot` in a new state (`*slot` null) or in the known state `*slot`.
    fn store_snapshot(
        &mut self,
        slot: &mut fmi2FMUstate,
        snapshot: Snapshot<M>,
        function: &str,
    ) -> fmi2Status {
        if slot.is_null() {
            let boxed = Box::new(snapshot);
            *slot = handle(&boxed);
            self.snapshots.push(boxed);
        } else {
            match self.known_snapshot(*slot, function) {
                Ok(i) => *self.snapshots[i] = snapshot,
                Err(s) => return s,
            }
        }
        fmi2Status::fmi2OK
    }
}

/// `fmi2GetFMUstate`.
///
/// # Safety
/// `c` is null or a live component of `M` not in use by another call; a non-null `state`
/// points to a writable `fmi2FMUstate` (null, or a state of this instance).
pub unsafe fn get_fmu_state<M: FmuModel>(c: fmi2Component, state: *mut fmi2FMUstate) -> fmi2Status {
    // SAFETY: `c` is null or a live, unaliased component of `M` (contract).
    let instance = unsafe { Instance::<M>::from_component(c) };
    // SAFETY: a non-null `state` is writable and the host's for this call (contract).
    let slot = unsafe { c_out(state) };
    guard(instance, Call::StateHandling, "fmi2GetFMUstate", |inst| {
        let Some(slot) = slot else {
            return inst.fail(
                fmi2Status::fmi2Error,
                "fmi2GetFMUstate: FMUstate pointer is null",
            );
        };
        let snapshot = inst.snapshot();
        inst.store_snapshot(slot, snapshot, "fmi2GetFMUstate")
    })
}

/// `fmi2SetFMUstate`.
///
/// # Safety
/// `c` is null or a live component of `M` not in use by another call (`state` is only
/// compared, any value is safe).
pub unsafe fn set_fmu_state<M: FmuModel>(c: fmi2Component, state: fmi2FMUstate) -> fmi2Status {
    // SAFETY: `c` is null or a live, unaliased component of `M` (contract).
    let instance = unsafe { Instance::<M>::from_component(c) };
    guard(
        instance,
        Call::StateHandling,
        "fmi2SetFMUstate",
        |inst| match inst.known_snapshot(state, "fmi2SetFMUstate") {
            Ok(i) => {
                let s = (*inst.snapshots[i]).clone();
                inst.restore(&s);
                fmi2Status::fmi2OK
            }
            Err(s) => s,
        },
    )
}

/// `fmi2FreeFMUstate`.
///
/// # Safety
/// `c` is null or a live component of `M` not in use by another call; a non-null `state`
/// points to a writable `fmi2FMUstate`.
pub unsafe fn free_fmu_state<M: FmuModel>(
    c: fmi2Component,
    state: *mut fmi2FMUstate,
) -> fmi2Status {
    // SAFETY: `c` is null or a live, unaliased component of `M` (contract).
    let instance = unsafe { Instance::<M>::from_component(c) };
    // SAFETY: a non-null `state` is writable and the host's for this call (contract).
    let slot = unsafe { c_out(state) };
    guard(instance, Call::StateHandling, "fmi2FreeFMUstate", |inst| {
        let Some(slot) = slot.filter(|s| !s.is_null()) else {
            return fmi2Status::fmi2OK;
        };
        match inst.known_snapshot(*slot, "fmi2FreeFMUstate") {
            Ok(i) => {
                inst.snapshots.swap_remove(i);
                *slot = std::ptr::null_mut();
                fmi2Status::fmi2OK
            }
            Err(s) => s,
        }
    })
}

/// Serialized form: `SNAPSHOT_MAGIC`, the model identifier, a NUL, the GUID of the FMU
/// that wrote it (`guid`: a regenerated FMU shares the binary and the identifier but not
/// the GUID), a NUL, the postcard encoding of the snapshot, and the CRC-32 of everything
/// before it (4 bytes, little endian).
pub(super) fn serialize_snapshot<M: FmuModel>(
    s: &Snapshot<M>,
    guid: &str,
) -> Result<Vec<u8>, String> {
    let mut bytes = SNAPSHOT_MAGIC.to_vec();
    bytes.extend_from_slice(M::INFO.model_identifier.as_bytes());
    bytes.push(0);
    bytes.extend_from_slice(guid.as_bytes());
    bytes.push(0);
    let mut bytes = postcard::to_extend(s, bytes)
        .map_err(|e| format!("cannot serialize the FMU state: {e}"))?;
    let crc = crc32fast::hash(&bytes);
    bytes.extend_from_slice(&crc.to_le_bytes());
    Ok(bytes)
}

/// Reads a serialized snapshot: header, checksum, the GUID (`guid`, the reading FMU's:
/// FMI 2.0 section 2.1.8, a state belongs to the FMU that serialized it), exactly one
/// snapshot and no trailing bytes. The values are checked by [`Instance::check_restored`].
pub(super) fn deserialize_snapshot<M: FmuModel>(
    bytes: &[u8],
    guid: &str,
) -> Result<Snapshot<M>, String> {
    let id = M::INFO.model_identifier.as_bytes();
    let header_len = SNAPSHOT_MAGIC.len() + id.len() + 1;
    let magic = bytes.get(..SNAPSHOT_MAGIC.len());
    for (old, lacks) in [
        (b"properS1", "without a checksum"),
        (b"properS2", "without the GUID of the FMU that wrote it"),
    ] {
        if magic == Some(old.as_slice()) {
            return Err(format!(
                "the serialized state was written by an older version of this FMU (format {}, {lacks}); serialize it again",
                String::from_utf8_lossy(old)
            ));
        }
    }
    if bytes.len() < header_len + 4
        || magic != Some(SNAPSHOT_MAGIC.as_slice())
        || &bytes[SNAPSHOT_MAGIC.len()..header_len - 1] != id
        || bytes[header_len - 1] != 0
    {
        return Err(format!(
            "the serialized state is not a state of {} (bad header)",
            M::INFO.model_identifier
        ));
    }
    let (body, crc) = bytes.split_at(bytes.len() - 4);
    let stored = u32::from_le_bytes(crc.try_into().expect("4 bytes"));
    let computed = crc32fast::hash(body);
    if stored != computed {
        return Err(format!(
            "the serialized state is corrupt: its checksum is {stored:#010x} but its {} bytes give {computed:#010x}",
            bytes.len()
        ));
    }
    let after_header = &body[header_len..];
    let Some(end) = after_header.iter().position(|&b| b == 0) else {
        return Err("the serialized state is corrupt: no GUID".into());
    };
    let written_by = String::from_utf8_lossy(&after_header[..end]);
    if written_by != guid {
        return Err(format!(
            "the serialized state was written by another build of {} (GUID {written_by}), not by this FMU (GUID {guid}): a state can only be restored into the FMU that serialized it (FMI 2.0 section 2.1.8)",
            M::INFO.model_identifier
        ));
    }
    let (snapshot, rest) = postcard::take_from_bytes(&after_header[end + 1..])
        .map_err(|e| format!("the serialized state is corrupt: {e}"))?;
    if !rest.is_empty() {
        return Err(format!(
            "the serialized state has {} bytes after the state",
            rest.len()
        ));
    }
    Ok(snapshot)
}

impl<M: FmuModel> Instance<M> {
    /// Why a deserialized snapshot may not be used, if it may not: a non-finite time, a
    /// declared Real that is not finite, a parameter outside its declared range, or what
    /// [`FmuModel::validate_state`] refuses.
    fn check_restored(&self, s: &Snapshot<M>) -> Result<(), String> {
        let clock = &s.clock;
        if !(s.start_time.is_finite()
            && clock.base.is_finite()
            && clock.step.is_finite()
            && clock.step >= 0.0
            && clock.now().is_finite())
        {
            return Err(format!(
                "its time is not finite (start {:e}, base {:e}, step {:e}, count {})",
                s.start_time, clock.base, clock.step, clock.count
            ));
        }
        for v in &self.vars {
            let value = match &v.accessor {
                Accessor::Real(get, _) => get(&s.model),
                Accessor::Integer(get, _) => f64::from(get(&s.model)),
                _ => continue,
            };
            if !value.is_finite() {
                return Err(format!("{} = {value} is not finite", v.name));
            }
            if matches!(v.role, Role::Parameter | Role::TunableParameter) {
                check_range(v, value)?;
            }
        }
        s.model
            .validate_state()
            .map_err(|e| e.message().to_string())
    }
}

/// `fmi2SerializedFMUstateSize`.
///
/// # Safety
/// `c` is null or a live component of `M` not in use by another call; a non-null `size`
/// points to a writable `size_t`.
pub unsafe fn serialized_fmu_state_size<M: FmuModel>(
    c: fmi2Component,
    state: fmi2FMUstate,
    size: *mut usize,
) -> fmi2Status {
    // SAFETY: `c` is null or a live, unaliased component of `M` (contract).
    let instance = unsafe { Instance::<M>::from_component(c) };
    // SAFETY: a non-null `size` is writable and the host's for this call (contract).
    let size = unsafe { c_out(size) };
    guard(
        instance,
        Call::StateHandling,
        "fmi2SerializedFMUstateSize",
        |inst| {
            let Some(size) = size else {
                return inst.fail(
                    fmi2Status::fmi2Error,
                    "fmi2SerializedFMUstateSize: size pointer is null",
                );
            };
            let i = match inst.known_snapshot(state, "fmi2SerializedFMUstateSize") {
                Ok(i) => i,
                Err(s) => return s,
            };
            match serialize_snapshot::<M>(&inst.snapshots[i], &inst.guid) {
                Ok(bytes) => {
                    *size = bytes.len();
                    fmi2Status::fmi2OK
                }
                Err(m) => inst.fail(fmi2Status::fmi2Error, &m),
            }
        },
    )
}

/// `fmi2SerializeFMUstate`.
///
/// # Safety
/// `c` is null or a live component of `M` not in use by another call; a non-null
/// `serialized` points to `size` writable bytes.
pub unsafe fn serialize_fmu_state<M: FmuModel>(
    c: fmi2Component,
    state: fmi2FMUstate,
    serialized: *mut fmi2Byte,
    size: usize,
) -> fmi2Status {
    // SAFETY: `c` is null or a live, unaliased component of `M` (contract).
    let instance = unsafe { Instance::<M>::from_component(c) };
    // SAFETY: a non-null `serialized` has `size` writable bytes, the host's for this call
    // (contract); `fmi2Byte` and `u8` have the same layout.
    let out = unsafe { c_slice_mut(serialized.cast::<u8>(), size) };
    guard(
        instance,
        Call::StateHandling,
        "fmi2SerializeFMUstate",
        |inst| {
            let i = match inst.known_snapshot(state, "fmi2SerializeFMUstate") {
                Ok(i) => i,
                Err(s) => return s,
            };
            let bytes = match serialize_snapshot::<M>(&inst.snapshots[i], &inst.guid) {
                Ok(b) => b,
                Err(m) => return inst.fail(fmi2Status::fmi2Error, &m),
            };
            if size != bytes.len() {
                let m = format!(
                    "fmi2SerializeFMUstate: buffer size {size} != serialized size {} (ask fmi2SerializedFMUstateSize)",
                    bytes.len()
                );
                return inst.fail(fmi2Status::fmi2Error, &m);
            }
            let Ok(out) = out else {
                return inst.fail(
                    fmi2Status::fmi2Error,
                    "fmi2SerializeFMUstate: buffer is null",
                );
            };
            out.copy_from_slice(&bytes);
            fmi2Status::fmi2OK
        },
    )
}

/// `fmi2DeSerializeFMUstate`.
///
/// # Safety
/// `c` is null or a live component of `M` not in use by another call; a non-null
/// `serialized` points to `size` readable bytes; a non-null `state` points to a writable
/// `fmi2FMUstate` (null, or a state of this instance).
pub unsafe fn deserialize_fmu_state<M: FmuModel>(
    c: fmi2Component,
    serialized: *const fmi2Byte,
    size: usize,
    state: *mut fmi2FMUstate,
) -> fmi2Status {
    // SAFETY: `c` is null or a live, unaliased component of `M` (contract).
    let instance = unsafe { Instance::<M>::from_component(c) };
    // SAFETY: a non-null `serialized` has `size` bytes valid for this call (contract);
    // `fmi2Byte` and `u8` have the same layout.
    let bytes = unsafe { c_slice(serialized.cast::<u8>(), size) };
    // SAFETY: a non-null `state` is writable and the host's for this call (contract).
    let slot = unsafe { c_out(state) };
    guard(
        instance,
        Call::StateHandling,
        "fmi2DeSerializeFMUstate",
        |inst| {
            let (Ok(bytes), Some(slot)) = (bytes, slot) else {
                return inst.fail(
                    fmi2Status::fmi2Error,
                    "fmi2DeSerializeFMUstate: buffer or FMUstate pointer is null",
                );
            };
            let snapshot = match deserialize_snapshot::<M>(bytes, &inst.guid) {
                Ok(s) => s,
                Err(m) => {
                    return inst.fail(
                        fmi2Status::fmi2Error,
                        &format!("fmi2DeSerializeFMUstate: {m}"),
                    );
                }
            };
            if let Err(m) = inst.check_restored(&snapshot) {
                let m = format!("fmi2DeSerializeFMUstate: the serialized state is refused: {m}");
                return inst.fail(fmi2Status::fmi2Error, &m);
            }
            inst.store_snapshot(slot, snapshot, "fmi2DeSerializeFMUstate")
        },
    )
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::model::{Declarations, InstanceContext, ModelError, ModelInfo};

    #[derive(Debug, Clone, serde::Serialize, serde::Deserialize)]
    struct Tiny(f64);

    impl FmuModel for Tiny {
        const INFO: ModelInfo = ModelInfo {
            model_name: "Tiny",
            model_identifier: "Tiny",
            description: "",
            author: "",
            version: "1",
            start_time: 0.0,
            stop_time: 1.0,
            step_size: 0.1,
        };
        fn declare(_: &mut Declarations<Self>) {}
        fn instantiate(_: &InstanceContext) -> Result<Self, ModelError> {
            Ok(Tiny(0.0))
        }
        fn do_step(&mut self, _: f64, _: f64) -> Result<(), ModelError> {
            Ok(())
        }
    }

    fn snapshot() -> Snapshot<Tiny> {
        Snapshot {
            model: Tiny(1.5),
            clock: Clock::at(2.0),
            start_time: 0.0,
            initialized: true,
        }
    }

    /// FMI 2.0 section 2.1.8: a serialized state belongs to its FMU. The one build reads
    /// its own state back; another build of the same binary (a regenerated FMU, other
    /// GUID) refuses it, naming both GUIDs.
    #[test]
    fn a_serialized_state_names_its_guid_and_another_build_refuses_it() {
        let (full, reduced) = ("{full-guid}", "{reduced-guid}");
        let bytes = serialize_snapshot(&snapshot(), full).unwrap();
        let back = deserialize_snapshot::<Tiny>(&bytes, full).unwrap();
        assert_eq!(back.model.0, 1.5);
        let e = deserialize_snapshot::<Tiny>(&bytes, reduced).err().unwrap();
        assert!(
            e.contains("another build of Tiny (GUID {full-guid})")
                && e.contains("this FMU (GUID {reduced-guid})")
                && e.contains("2.1.8"),
            "{e}"
        );
        let mut old = bytes.clone();
        old[..8].copy_from_slice(b"properS2");
        let e = deserialize_snapshot::<Tiny>(&old, full).err().unwrap();
        assert!(e.contains("format properS2, without the GUID"), "{e}");
    }
}
