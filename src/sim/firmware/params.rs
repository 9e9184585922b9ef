//! The simulated parameter table (port 2): typed values addressed by "group.name" or id.
//!
//! Firmware rules (crazyflie-firmware `param_logic.c`): ids are the index in the TOC; the type byte uses bits 1–0
//! size, bit 2 float, bit 3 unsigned, bit 6 read-only. Set by name must carry the
//! param's type with the core/RO/extended bits masked off, else EINVAL (22); an unknown name
//! answers ENOENT (2); a read-only param answers EACCES (13).

/// Error numbers the firmware answers with.
pub const ENOENT: u8 = 2;
pub const EACCES: u8 = 13;
pub const EINVAL: u8 = 22;

/// Param type codes (low nibble of the TOC type byte).
pub const TYPE_U8: u8 = 0x08;
pub const TYPE_U16: u8 = 0x09;
pub const TYPE_U32: u8 = 0x0A;
pub const TYPE_I8: u8 = 0x00;
pub const TYPE_FLOAT: u8 = 0x06;
/// Read-only flag of the TOC type byte.
pub const FLAG_READ_ONLY: u8 = 0x40;

/// A param value.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum ParamValue {
    U8(u8),
    U16(u16),
    U32(u32),
    I8(i8),
    Float(f32),
}

impl ParamValue {
    pub fn type_code(&self) -> u8 {
        match self {
            ParamValue::U8(_) => TYPE_U8,
            ParamValue::U16(_) => TYPE_U16,
            ParamValue::U32(_) => TYPE_U32,
            ParamValue::I8(_) => TYPE_I8,
            ParamValue::Float(_) => TYPE_FLOAT,
        }
    }

    /// Little-endian bytes.
    pub fn to_bytes(&self) -> Vec<u8> {
        match self {
            ParamValue::U8(v) => vec![*v],
            ParamValue::U16(v) => v.to_le_bytes().to_vec(),
            ParamValue::U32(v) => v.to_le_bytes().to_vec(),
            ParamValue::I8(v) => v.to_le_bytes().to_vec(),
            ParamValue::Float(v) => v.to_le_bytes().to_vec(),
        }
    }

    /// Decode `bytes` as a value of the same type as `self`; `None` if too short.
    pub fn same_type_from(&self, bytes: &[u8]) -> Option<ParamValue> {
        Some(match self {
            ParamValue::U8(_) => ParamValue::U8(*bytes.first()?),
            ParamValue::U16(_) => {
                ParamValue::U16(u16::from_le_bytes(bytes.get(..2)?.try_into().ok()?))
            }
            ParamValue::U32(_) => {
                ParamValue::U32(u32::from_le_bytes(bytes.get(..4)?.try_into().ok()?))
            }
            ParamValue::I8(_) => ParamValue::I8(i8::from_le_bytes([*bytes.first()?])),
            ParamValue::Float(_) => {
                ParamValue::Float(f32::from_le_bytes(bytes.get(..4)?.try_into().ok()?))
            }
        })
    }

    /// As an integer (floats truncated), for the firmware model's own use.
    pub fn as_i64(&self) -> i64 {
        match *self {
            ParamValue::U8(v) => i64::from(v),
            ParamValue::U16(v) => i64::from(v),
            ParamValue::U32(v) => i64::from(v),
            ParamValue::I8(v) => i64::from(v),
            ParamValue::Float(v) => v as i64,
        }
    }

    pub fn as_f64(&self) -> f64 {
        match *self {
            ParamValue::Float(v) => f64::from(v),
            other => other.as_i64() as f64,
        }
    }
}

/// One TOC entry.
#[derive(Debug, Clone, PartialEq)]
pub struct ParamEntry {
    pub group: &'static str,
    pub name: &'static str,
    pub value: ParamValue,
    pub read_only: bool,
}

impl ParamEntry {
    /// The TOC type byte.
    pub fn type_byte(&self) -> u8 {
        self.value.type_code() | if self.read_only { FLAG_READ_ONLY } else { 0 }
    }
}

/// Why a write was refused (the errno answered).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ParamWriteError {
    NotFound,
    WrongType,
    ReadOnly,
}

impl ParamWriteError {
    pub fn errno(self) -> u8 {
        match self {
            ParamWriteError::NotFound => ENOENT,
            ParamWriteError::WrongType => EINVAL,
            ParamWriteError::ReadOnly => EACCES,
        }
    }
}

/// The table of params a simulated Crazyflie exposes.
#[derive(Debug, Clone)]
pub struct ParamTable {
    entries: Vec<ParamEntry>,
}

impl Default for ParamTable {
    fn default() -> Self {
        Self::new()
    }
}

impl ParamTable {
    /// The params the simulated firmware knows, with the firmware's defaults.
    pub fn new() -> Self {
        let rw = |group, name, value| ParamEntry {
            group,
            name,
            value,
            read_only: false,
        };
        let entries = vec![
            rw("stabilizer", "estimator", ParamValue::U8(0)),
            rw("stabilizer", "controller", ParamValue::U8(0)),
            rw("stabilizer", "stop", ParamValue::U8(0)),
            rw("kalman", "resetEstimation", ParamValue::U8(0)),
            rw("locSrv", "extPosStdDev", ParamValue::Float(0.01)),
            rw("locSrv", "extQuatStdDev", ParamValue::Float(4.5e-3)),
            rw("hlCommander", "groupmask", ParamValue::U8(0)),
            rw("commander", "enHighLevel", ParamValue::U8(0)),
            rw("supervisor", "landedTimeout", ParamValue::U16(3000)),
            ParamEntry {
                group: "firmware",
                name: "modified",
                value: ParamValue::U8(0),
                read_only: true,
            },
        ];
        Self { entries }
    }

    pub fn entries(&self) -> &[ParamEntry] {
        &self.entries
    }

    pub fn id_of(&self, group: &str, name: &str) -> Option<u16> {
        self.entries
            .iter()
            .position(|e| e.group == group && e.name == name)
            .and_then(|i| u16::try_from(i).ok())
    }

    pub fn get(&self, group: &str, name: &str) -> Option<ParamValue> {
        self.entries
            .iter()
            .find(|e| e.group == group && e.name == name)
            .map(|e| e.value)
    }

    pub fn by_id(&self, id: u16) -> Option<&ParamEntry> {
        self.entries.get(usize::from(id))
    }

    /// Write by id from raw value bytes (port 2 channel 2).
    pub fn write_by_id(&mut self, id: u16, bytes: &[u8]) -> Result<ParamValue, ParamWriteError> {
        let entry = self
            .entries
            .get_mut(usize::from(id))
            .ok_or(ParamWriteError::NotFound)?;
        if entry.read_only {
            return Err(ParamWriteError::ReadOnly);
        }
        let value = entry
            .value
            .same_type_from(bytes)
            .ok_or(ParamWriteError::WrongType)?;
        entry.value = value;
        Ok(value)
    }

    /// Set by name (port 2 channel 3 cmd 0) with the given type code and value bytes.
    pub fn set_by_name(
        &mut self,
        group: &str,
        name: &str,
        type_code: u8,
        bytes: &[u8],
    ) -> Result<(u16, ParamValue), ParamWriteError> {
        let id = self.id_of(group, name).ok_or(ParamWriteError::NotFound)?;
        let entry = &self.entries[usize::from(id)];
        if entry.read_only {
            return Err(ParamWriteError::ReadOnly);
        }
        if type_code & 0x0F != entry.value.type_code() {
            return Err(ParamWriteError::WrongType);
        }
        let value = self.write_by_id(id, bytes)?;
        Ok((id, value))
    }

    /// Overwrite a value from inside the firmware model (e.g. a self-clearing flag).
    pub fn set_internal(&mut self, group: &str, name: &str, value: ParamValue) {
        if let Some(e) = self
            .entries
            .iter_mut()
            .find(|e| e.group == group && e.name == name)
        {
            e.value = value;
        }
    }

    /// A stable identifier of the TOC (CRC-32 over every "group.name:type").
    pub fn toc_crc(&self) -> u32 {
        let crc = crc::Crc::<u32>::new(&crc::CRC_32_ISO_HDLC);
        let mut digest = crc.digest();
        for e in &self.entries {
            digest.update(e.group.as_bytes());
            digest.update(b".");
            digest.update(e.name.as_bytes());
            digest.update(&[e.type_byte()]);
        }
        digest.finalize()
    }
}
