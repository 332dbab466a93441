//! The UDP packet format between a device driver and the engine (`docs/protocol.md`).
//!
//! Two fixed-size little-endian datagrams, each opening with a 4-byte magic and a 2-byte
//! version: the driver's [`StatePacket`] (sequence, driver timestamp, position, optional
//! velocity) and the engine's [`ForcePacket`] (sequence and timestamp echo, period, force,
//! penetration for the operator's display, [`Status`] flags). Decoding checks the header, the
//! length and the reserved bits; whether the numbers are finite is the engine's business.

/// Magic of a driver-to-engine packet: ASCII `NTLS` (nanotele state).
pub const STATE_MAGIC: [u8; 4] = *b"NTLS";
/// Magic of an engine-to-driver packet: ASCII `NTLF` (nanotele force).
pub const FORCE_MAGIC: [u8; 4] = *b"NTLF";
/// Protocol version of both packets.
pub const VERSION: u16 = 1;
/// Length of a [`StatePacket`] [bytes].
pub const STATE_LEN: usize = 40;
/// Length of a [`ForcePacket`] [bytes].
pub const FORCE_LEN: usize = 48;
/// Bit of [`StatePacket`]'s flags word: the velocity field holds a measured velocity.
pub const HAS_VELOCITY: u16 = 1;

/// Why a datagram is not a packet of the expected kind.
#[derive(Debug, Clone, Copy, PartialEq, Eq, thiserror::Error)]
pub enum DecodeError {
    /// Shorter than the packet (or than the 8-byte header).
    #[error("truncated packet: {len} bytes")]
    Truncated {
        /// Length received [bytes].
        len: usize,
    },
    /// Longer than the packet.
    #[error("oversized packet: {len} bytes")]
    Oversized {
        /// Length received [bytes].
        len: usize,
    },
    /// The first four bytes are not the magic.
    #[error("wrong magic {found:02x?}")]
    WrongMagic {
        /// The bytes found.
        found: [u8; 4],
    },
    /// Magic right, version unknown.
    #[error("unsupported protocol version {found} (this engine speaks {VERSION})")]
    WrongVersion {
        /// The version found.
        found: u16,
    },
    /// Reserved flag bits are set.
    #[error("reserved flag bits set: {flags:#06x}")]
    Malformed {
        /// The flags word.
        flags: u16,
    },
}

/// Driver to engine: the device's state at one of the driver's samples.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct StatePacket {
    /// Sequence number, increasing by one per driver sample.
    pub sequence: u64,
    /// Driver's timestamp [ns] on its own clock, echoed back untouched.
    pub driver_time_ns: u64,
    /// Device position [m], positive toward the sample.
    pub position_m: f64,
    /// Device velocity [m/s] if the driver measures one.
    pub velocity_m_per_s: Option<f64>,
}

impl StatePacket {
    /// The 40 bytes on the wire.
    pub fn encode(&self) -> [u8; STATE_LEN] {
        let mut b = [0u8; STATE_LEN];
        b[0..4].copy_from_slice(&STATE_MAGIC);
        b[4..6].copy_from_slice(&VERSION.to_le_bytes());
        let flags = if self.velocity_m_per_s.is_some() {
            HAS_VELOCITY
        } else {
            0
        };
        b[6..8].copy_from_slice(&flags.to_le_bytes());
        b[8..16].copy_from_slice(&self.sequence.to_le_bytes());
        b[16..24].copy_from_slice(&self.driver_time_ns.to_le_bytes());
        b[24..32].copy_from_slice(&self.position_m.to_le_bytes());
        b[32..40].copy_from_slice(&self.velocity_m_per_s.unwrap_or(0.0).to_le_bytes());
        b
    }

    /// Parse a datagram.
    pub fn decode(b: &[u8]) -> Result<Self, DecodeError> {
        let flags = header(b, STATE_MAGIC, STATE_LEN)?;
        if flags & !HAS_VELOCITY != 0 {
            return Err(DecodeError::Malformed { flags });
        }
        Ok(Self {
            sequence: u64_at(b, 8),
            driver_time_ns: u64_at(b, 16),
            position_m: f64_at(b, 24),
            velocity_m_per_s: (flags & HAS_VELOCITY != 0).then(|| f64_at(b, 32)),
        })
    }
}

/// Status flags of a [`ForcePacket`] (a bit set).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, serde::Serialize)]
pub struct Status(pub u16);

impl Status {
    /// The force cap or the step limit changed the loop's force this period.
    pub const SATURATED: u16 = 1;
    /// The session is faulted (watchdog or environment failure); the force is ramping to or
    /// at zero.
    pub const FAULTED: u16 = 2;
    /// The local controller injects damping (b* > 0).
    pub const DAMPING_ACTIVE: u16 = 4;
    /// The force is ramping: in at the start, or down on silence or at the end.
    pub const RAMPING: u16 = 8;
    /// No new packet arrived for this period: the last position was held.
    pub const STALE: u16 = 16;
    /// The last packet of the session: the force is zero and the engine stops.
    pub const ENDED: u16 = 32;
    /// All defined bits.
    pub const ALL: u16 = 63;

    /// Whether `bit` is set.
    pub fn has(self, bit: u16) -> bool {
        self.0 & bit != 0
    }

    /// Set `bit` when `on`.
    pub fn set(&mut self, bit: u16, on: bool) {
        if on {
            self.0 |= bit;
        }
    }
}

/// Engine to driver: the force to render until the next packet.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ForcePacket {
    /// Sequence of the newest driver packet this force answers.
    pub sequence: u64,
    /// That packet's driver timestamp [ns], echoed.
    pub driver_time_ns: u64,
    /// Engine period index k (0 at the session start).
    pub period: u64,
    /// Force to render on the device along +x [N] (toward the sample).
    pub force_n: f64,
    /// Penetration depth of the environment [m] (positive in contact), for the operator's
    /// display.
    pub penetration_m: f64,
    /// Status flags.
    pub status: Status,
}

impl ForcePacket {
    /// The 48 bytes on the wire.
    pub fn encode(&self) -> [u8; FORCE_LEN] {
        let mut b = [0u8; FORCE_LEN];
        b[0..4].copy_from_slice(&FORCE_MAGIC);
        b[4..6].copy_from_slice(&VERSION.to_le_bytes());
        b[6..8].copy_from_slice(&self.status.0.to_le_bytes());
        b[8..16].copy_from_slice(&self.sequence.to_le_bytes());
        b[16..24].copy_from_slice(&self.driver_time_ns.to_le_bytes());
        b[24..32].copy_from_slice(&self.period.to_le_bytes());
        b[32..40].copy_from_slice(&self.force_n.to_le_bytes());
        b[40..48].copy_from_slice(&self.penetration_m.to_le_bytes());
        b
    }

    /// Parse a datagram.
    pub fn decode(b: &[u8]) -> Result<Self, DecodeError> {
        let flags = header(b, FORCE_MAGIC, FORCE_LEN)?;
        if flags & !Status::ALL != 0 {
            return Err(DecodeError::Malformed { flags });
        }
        Ok(Self {
            sequence: u64_at(b, 8),
            driver_time_ns: u64_at(b, 16),
            period: u64_at(b, 24),
            force_n: f64_at(b, 32),
            penetration_m: f64_at(b, 40),
            status: Status(flags),
        })
    }
}

/// Check magic, version and length; return the flags word.
fn header(b: &[u8], magic: [u8; 4], len: usize) -> Result<u16, DecodeError> {
    if b.len() < 8 {
        return Err(DecodeError::Truncated { len: b.len() });
    }
    let found = [b[0], b[1], b[2], b[3]];
    if found != magic {
        return Err(DecodeError::WrongMagic { found });
    }
    let version = u16::from_le_bytes([b[4], b[5]]);
    if version != VERSION {
        return Err(DecodeError::WrongVersion { found: version });
    }
    if b.len() < len {
        return Err(DecodeError::Truncated { len: b.len() });
    }
    if b.len() > len {
        return Err(DecodeError::Oversized { len: b.len() });
    }
    Ok(u16::from_le_bytes([b[6], b[7]]))
}

fn u64_at(b: &[u8], i: usize) -> u64 {
    let mut a = [0u8; 8];
    a.copy_from_slice(&b[i..i + 8]);
    u64::from_le_bytes(a)
}

fn f64_at(b: &[u8], i: usize) -> f64 {
    f64::from_bits(u64_at(b, i))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn state_round_trip_and_layout() {
        let p = StatePacket {
            sequence: 0x0102_0304_0506_0708,
            driver_time_ns: 42,
            position_m: -1.5e-3,
            velocity_m_per_s: Some(0.25),
        };
        let b = p.encode();
        assert_eq!(&b[0..4], b"NTLS");
        assert_eq!(&b[4..8], &[1, 0, 1, 0]);
        assert_eq!(&b[8..16], &[8, 7, 6, 5, 4, 3, 2, 1]); // little-endian
        assert_eq!(&b[24..32], &(-1.5e-3f64).to_le_bytes());
        assert_eq!(StatePacket::decode(&b), Ok(p));
        let q = StatePacket {
            velocity_m_per_s: None,
            ..p
        };
        assert_eq!(StatePacket::decode(&q.encode()), Ok(q));
        // NaN survives the codec bit for bit (the engine drops it, not the decoder)
        let n = StatePacket {
            position_m: f64::NAN,
            ..q
        };
        assert!(
            StatePacket::decode(&n.encode())
                .unwrap()
                .position_m
                .is_nan()
        );
    }

    #[test]
    fn force_round_trip_and_layout() {
        let mut status = Status::default();
        status.set(Status::SATURATED, true);
        status.set(Status::ENDED, true);
        let p = ForcePacket {
            sequence: 7,
            driver_time_ns: 99,
            period: 3,
            force_n: 1.25,
            penetration_m: 2e-9,
            status,
        };
        let b = p.encode();
        assert_eq!(&b[0..4], b"NTLF");
        assert_eq!(&b[6..8], &[33, 0]);
        assert_eq!(ForcePacket::decode(&b), Ok(p));
        assert!(p.status.has(Status::ENDED) && !p.status.has(Status::FAULTED));
    }

    #[test]
    fn every_kind_of_damage_is_named() {
        let good = StatePacket {
            sequence: 1,
            driver_time_ns: 2,
            position_m: 3.0,
            velocity_m_per_s: None,
        }
        .encode();
        assert_eq!(
            StatePacket::decode(&good[..5]),
            Err(DecodeError::Truncated { len: 5 })
        );
        assert_eq!(
            StatePacket::decode(&good[..39]),
            Err(DecodeError::Truncated { len: 39 })
        );
        assert_eq!(
            StatePacket::decode(&[]),
            Err(DecodeError::Truncated { len: 0 })
        );
        let mut long = good.to_vec();
        long.push(0);
        assert_eq!(
            StatePacket::decode(&long),
            Err(DecodeError::Oversized { len: 41 })
        );
        let mut m = good;
        m[0] = b'X';
        assert!(matches!(
            StatePacket::decode(&m),
            Err(DecodeError::WrongMagic { .. })
        ));
        // a force packet is not a state packet
        let f = ForcePacket {
            sequence: 0,
            driver_time_ns: 0,
            period: 0,
            force_n: 0.0,
            penetration_m: 0.0,
            status: Status::default(),
        }
        .encode();
        assert!(matches!(
            StatePacket::decode(&f[..STATE_LEN]),
            Err(DecodeError::WrongMagic { .. })
        ));
        let mut v = good;
        v[4] = 2;
        assert_eq!(
            StatePacket::decode(&v),
            Err(DecodeError::WrongVersion { found: 2 })
        );
        let mut r = good;
        r[6] = 0x80;
        assert_eq!(
            StatePacket::decode(&r),
            Err(DecodeError::Malformed { flags: 0x80 })
        );
    }
}
