//! The simulated log subsystem (port 5): a TOC of variables and up to 16 periodic blocks.
//!
//! Firmware rules (crazyflie-firmware `log.c`): create-v2 `[6, id, {u8 type, u16 var}…]`, append-v2 7,
//! start-v2 `[8, id, u16 period_ms]`, start v1 `[3, id, period/10ms]`, stop 4, delete 2,
//! reset 5; every control command is answered `[cmd, id, errno]`. Per variable the low
//! nibble of the type byte is the type the value is sent as (1 u8, 2 u16, 3 u32, 4 i8,
//! 5 i16, 6 i32, 7 float, 8 fp16). A block's values are at most 26 bytes (E2BIG); more than
//! 16 blocks → ENOMEM; existing id on create → EEXIST; unknown block or variable → ENOENT.
//! Data packets: `[block id][u24 timestamp ms][values…]` on channel 2 (encoded with
//! `firmware_protocol::wire`).

pub const ENOENT: u8 = 2;
pub const E2BIG: u8 = 7;
pub const ENOMEM: u8 = 12;
pub const EEXIST: u8 = 17;
pub const EINVAL: u8 = 22;

/// Maximum number of blocks and bytes of values per block.
pub const MAX_BLOCKS: usize = 16;
pub const MAX_BLOCK_BYTES: usize = 26;

/// One TOC variable.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct LogVariable {
    pub group: &'static str,
    pub name: &'static str,
    /// Log type code (1 u8 … 7 float).
    pub type_code: u8,
}

/// The variables of the simulated firmware, in TOC order. The firmware model supplies the
/// values in the same order (see `SimCrazyflie::log_values`).
pub const LOG_VARIABLES: &[LogVariable] = &[
    LogVariable {
        group: "stateEstimate",
        name: "x",
        type_code: 7,
    },
    LogVariable {
        group: "stateEstimate",
        name: "y",
        type_code: 7,
    },
    LogVariable {
        group: "stateEstimate",
        name: "z",
        type_code: 7,
    },
    LogVariable {
        group: "stateEstimate",
        name: "vx",
        type_code: 7,
    },
    LogVariable {
        group: "stateEstimate",
        name: "vy",
        type_code: 7,
    },
    LogVariable {
        group: "stateEstimate",
        name: "vz",
        type_code: 7,
    },
    LogVariable {
        group: "stateEstimate",
        name: "roll",
        type_code: 7,
    },
    LogVariable {
        group: "stateEstimate",
        name: "pitch",
        type_code: 7,
    },
    LogVariable {
        group: "stateEstimate",
        name: "yaw",
        type_code: 7,
    },
    LogVariable {
        group: "stateEstimate",
        name: "qx",
        type_code: 7,
    },
    LogVariable {
        group: "stateEstimate",
        name: "qy",
        type_code: 7,
    },
    LogVariable {
        group: "stateEstimate",
        name: "qz",
        type_code: 7,
    },
    LogVariable {
        group: "stateEstimate",
        name: "qw",
        type_code: 7,
    },
    LogVariable {
        group: "pm",
        name: "vbat",
        type_code: 7,
    },
    LogVariable {
        group: "pm",
        name: "batteryLevel",
        type_code: 1,
    },
    LogVariable {
        group: "pm",
        name: "state",
        type_code: 4,
    },
    LogVariable {
        group: "supervisor",
        name: "info",
        type_code: 2,
    },
    LogVariable {
        group: "radio",
        name: "rssi",
        type_code: 1,
    },
];

/// Index of a variable by name.
pub fn variable_id(group: &str, name: &str) -> Option<u16> {
    LOG_VARIABLES
        .iter()
        .position(|v| v.group == group && v.name == name)
        .and_then(|i| u16::try_from(i).ok())
}

/// Bytes of one value of log type `code`.
pub fn type_size(code: u8) -> Option<usize> {
    match code {
        1 | 4 => Some(1),
        2 | 5 | 8 => Some(2),
        3 | 6 | 7 => Some(4),
        _ => None,
    }
}

fn f32_to_f16_bits(value: f32) -> u16 {
    let bits = value.to_bits();
    let sign = ((bits >> 16) & 0x8000) as u16;
    let exponent = ((bits >> 23) & 0xFF) as i32;
    let mantissa = bits & 0x007F_FFFF;
    if exponent == 0xFF {
        return sign | 0x7C00 | if mantissa != 0 { 0x200 } else { 0 };
    }
    let e = exponent - 127 + 15;
    if e >= 0x1F {
        sign | 0x7C00
    } else if e <= 0 {
        sign
    } else {
        sign | ((e as u16) << 10) | ((mantissa >> 13) as u16)
    }
}

/// Encode `value` as log type `code` (saturating integer conversions).
pub fn encode_value(code: u8, value: f64, out: &mut Vec<u8>) {
    match code {
        1 => out.push(value.round().clamp(0.0, 255.0) as u8),
        2 => out.extend_from_slice(&(value.round().clamp(0.0, 65535.0) as u16).to_le_bytes()),
        3 => {
            out.extend_from_slice(&(value.round().clamp(0.0, u32::MAX as f64) as u32).to_le_bytes())
        }
        4 => out.extend_from_slice(&(value.round().clamp(-128.0, 127.0) as i8).to_le_bytes()),
        5 => out.extend_from_slice(&(value.round().clamp(-32768.0, 32767.0) as i16).to_le_bytes()),
        6 => out.extend_from_slice(
            &(value.round().clamp(i32::MIN as f64, i32::MAX as f64) as i32).to_le_bytes(),
        ),
        8 => out.extend_from_slice(&f32_to_f16_bits(value as f32).to_le_bytes()),
        _ => out.extend_from_slice(&(value as f32).to_le_bytes()),
    }
}

#[derive(Debug, Clone, PartialEq)]
struct LogBlock {
    id: u8,
    /// (variable index, log type to send as)
    items: Vec<(u16, u8)>,
    period_ms: Option<u64>,
    next_due_ms: u64,
}

impl LogBlock {
    fn bytes(&self) -> usize {
        self.items
            .iter()
            .map(|(_, t)| type_size(*t).unwrap_or(4))
            .sum()
    }
}

/// The block table.
#[derive(Debug, Clone, Default)]
pub struct LogBlocks {
    blocks: Vec<LogBlock>,
}

impl LogBlocks {
    fn check_items(items: &[(u16, u8)]) -> Result<(), u8> {
        for &(var, fetch) in items {
            if type_size(fetch).is_none() {
                return Err(EINVAL);
            }
            if usize::from(var) >= LOG_VARIABLES.len() {
                return Err(ENOENT);
            }
        }
        Ok(())
    }

    /// Create (v2) block `id` with `(variable id, log type code)` items; returns errno.
    pub fn create(&mut self, id: u8, items: &[(u16, u8)]) -> u8 {
        if self.blocks.iter().any(|b| b.id == id) {
            return EEXIST;
        }
        if self.blocks.len() >= MAX_BLOCKS {
            return ENOMEM;
        }
        if let Err(e) = Self::check_items(items) {
            return e;
        }
        let block = LogBlock {
            id,
            items: items.to_vec(),
            period_ms: None,
            next_due_ms: 0,
        };
        if block.bytes() > MAX_BLOCK_BYTES {
            return E2BIG;
        }
        self.blocks.push(block);
        0
    }

    /// Append (v2) items to block `id`; returns errno.
    pub fn append(&mut self, id: u8, items: &[(u16, u8)]) -> u8 {
        if let Err(e) = Self::check_items(items) {
            return e;
        }
        let Some(block) = self.blocks.iter_mut().find(|b| b.id == id) else {
            return ENOENT;
        };
        let mut grown = block.clone();
        grown.items.extend_from_slice(items);
        if grown.bytes() > MAX_BLOCK_BYTES {
            return E2BIG;
        }
        *block = grown;
        0
    }

    /// Start block `id` with `period_ms` from firmware time `now_ms`; returns errno.
    pub fn start(&mut self, id: u8, period_ms: u64, now_ms: u64) -> u8 {
        let Some(block) = self.blocks.iter_mut().find(|b| b.id == id) else {
            return ENOENT;
        };
        if period_ms == 0 {
            return EINVAL;
        }
        block.period_ms = Some(period_ms);
        block.next_due_ms = now_ms + period_ms;
        0
    }

    pub fn stop(&mut self, id: u8) -> u8 {
        match self.blocks.iter_mut().find(|b| b.id == id) {
            Some(b) => {
                b.period_ms = None;
                0
            }
            None => ENOENT,
        }
    }

    pub fn delete(&mut self, id: u8) -> u8 {
        let before = self.blocks.len();
        self.blocks.retain(|b| b.id != id);
        if self.blocks.len() < before {
            0
        } else {
            ENOENT
        }
    }

    pub fn reset(&mut self) {
        self.blocks.clear();
    }

    /// `(block id, timestamp ms, value bytes)` of every block due at `now_ms`.
    /// `values[i]` is the current value of `LOG_VARIABLES[i]`.
    pub fn due(&mut self, now_ms: u64, values: &[f64]) -> Vec<(u8, u32, Vec<u8>)> {
        let mut out = Vec::new();
        for block in &mut self.blocks {
            let Some(period) = block.period_ms else {
                continue;
            };
            if now_ms < block.next_due_ms {
                continue;
            }
            block.next_due_ms = now_ms + period;
            let ts = (now_ms & 0x00FF_FFFF) as u32;
            let mut data = Vec::with_capacity(block.bytes());
            for (var, fetch) in &block.items {
                let v = values.get(usize::from(*var)).copied().unwrap_or(0.0);
                encode_value(*fetch, v, &mut data);
            }
            out.push((block.id, ts, data));
        }
        out
    }
}
