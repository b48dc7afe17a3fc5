//! The DDS link of a Unitree robot: a reader of `rt/lowstate` and a writer of `rt/lowcmd`,
//! key-less topics with the SDK's type names, best-effort keep-last-1 (what the robot's
//! CycloneDDS matches), payloads in our own XCDR1 encoding ([`super::wire`]).
use crate::error::DeployError;
use rustdds::bytes::Bytes;
use rustdds::no_key::{DataReader, DataWriter};
use rustdds::{
    DomainParticipant, DomainParticipantBuilder, QosPolicyBuilder, RepresentationIdentifier,
    TopicKind, no_key, policy,
};
use std::collections::BTreeSet;
use std::net::IpAddr;

/// A payload as it travels (the DDS layer adds and strips the 4-byte CDR_LE header).
#[derive(Debug, Clone)]
pub struct Payload(pub Vec<u8>);

/// Passes payloads through untouched: the messages are encoded by [`super::wire`].
pub struct Raw;

#[derive(Clone)]
pub struct RawDecoder;

impl<'de> no_key::Decode<'de, Payload> for RawDecoder {
    type Error = std::io::Error;
    fn decode_bytes(
        self,
        bytes: &'de [u8],
        _rep: RepresentationIdentifier,
    ) -> Result<Payload, Self::Error> {
        Ok(Payload(bytes.to_vec()))
    }
}

impl no_key::DeserializerAdapter<Payload> for Raw {
    type Error = std::io::Error;
    type Decoded = Payload;
    fn supported_encodings() -> &'static [RepresentationIdentifier] {
        &[RepresentationIdentifier::CDR_LE]
    }
    fn transform_decoded(d: Payload) -> Payload {
        d
    }
}

impl no_key::DefaultDecoder<Payload> for Raw {
    type Decoder = RawDecoder;
    const DECODER: RawDecoder = RawDecoder;
}

impl no_key::SerializerAdapter<Payload> for Raw {
    type Error = std::io::Error;
    fn output_encoding() -> RepresentationIdentifier {
        RepresentationIdentifier::CDR_LE
    }
    fn to_bytes(v: &Payload) -> Result<Bytes, Self::Error> {
        Ok(Bytes::from(v.0.clone()))
    }
}

/// The IPv4 address of the network interface `name` (`lo`, `eth0`, ...).
pub fn interface_address(name: &str) -> Option<IpAddr> {
    let mut addrs: *mut libc::ifaddrs = std::ptr::null_mut();
    // SAFETY: getifaddrs fills a list the caller frees with freeifaddrs; it is only read below.
    if unsafe { libc::getifaddrs(&mut addrs) } != 0 {
        return None;
    }
    let mut found = None;
    let mut p = addrs;
    while !p.is_null() {
        // SAFETY: `p` is a node of the list getifaddrs returned, not freed yet.
        let a = unsafe { &*p };
        // SAFETY: ifa_name is a NUL-terminated string owned by the list.
        let n = unsafe { std::ffi::CStr::from_ptr(a.ifa_name) };
        if n.to_str() == Ok(name) && !a.ifa_addr.is_null() {
            // SAFETY: ifa_addr is non-null and points to a sockaddr of the family it names.
            let fam = unsafe { (*a.ifa_addr).sa_family } as i32;
            if fam == libc::AF_INET {
                // SAFETY: for AF_INET the sockaddr is a sockaddr_in.
                let sin = unsafe { &*(a.ifa_addr as *const libc::sockaddr_in) };
                found = Some(IpAddr::from(
                    u32::from_be(sin.sin_addr.s_addr).to_be_bytes(),
                ));
                break;
            }
        }
        p = a.ifa_next;
    }
    // SAFETY: frees the list getifaddrs allocated, once.
    unsafe { libc::freeifaddrs(addrs) };
    found
}

/// The two topics of a robot's low-level control.
pub struct Link {
    _participant: DomainParticipant,
    reader: DataReader<Payload, Raw>,
    writer: DataWriter<Payload, Raw>,
    /// Every DDS writer a state has come from (GUIDs): one robot is one writer.
    writers: BTreeSet<[u8; 16]>,
}

/// States the reader keeps between two polls: every writer's, at 500 Hz for more than 50 ms
/// (a 50 Hz poll sees 10 per writer).
const STATES_KEPT: i32 = 64;

/// A writer's GUID as DDS tools print it: the 12-byte prefix and the 4-byte entity id, in hex.
pub fn guid_hex(g: &[u8; 16]) -> String {
    use anybipe_runfiles::digest::hex;
    format!("{}.{}", hex(&g[..12]), hex(&g[12..]))
}

impl Link {
    /// Joins DDS domain `domain` on the interface `interface` only, with the state and command
    /// types of the robot's message family.
    pub fn open(
        domain: u16,
        interface: &str,
        state_type: &str,
        cmd_type: &str,
    ) -> Result<Self, DeployError> {
        let err = |message: String| DeployError::Robot {
            robot: format!("unitree on {interface}"),
            message,
        };
        let addr = interface_address(interface).ok_or_else(|| {
            err(format!(
                "no network interface `{interface}` with an IPv4 address on this machine"
            ))
        })?;
        let participant = DomainParticipantBuilder::new(domain)
            .with_only_networks([addr])
            .build()
            .map_err(|e| err(format!("DDS participant on domain {domain}: {e:?}")))?;
        let keep_last = |depth| {
            QosPolicyBuilder::new()
                .reliability(policy::Reliability::BestEffort)
                .history(policy::History::KeepLast { depth })
                .durability(policy::Durability::Volatile)
                .build()
        };
        let qos = keep_last(1);
        let topic = |name: &str, ty: &str| {
            participant
                .create_topic(name.to_string(), ty.to_string(), &qos, TopicKind::NoKey)
                .map_err(|e| err(format!("topic {name}: {e:?}")))
        };
        let state = topic("rt/lowstate", state_type)?;
        let cmd = topic("rt/lowcmd", cmd_type)?;
        // The reader keeps every state between two polls, not only the newest: with one kept, a
        // second robot whose samples always came just before the first's was never seen (both
        // on fixed 500 Hz clocks; 2 of 7 quiet runs of the mid-run test went the full 20 s
        // unseen). `newest` still returns the last.
        let reader_qos = keep_last(STATES_KEPT);
        let reader = participant
            .create_subscriber(&qos)
            .map_err(|e| err(format!("subscriber: {e:?}")))?
            .create_datareader_no_key::<Payload, Raw>(&state, Some(reader_qos))
            .map_err(|e| err(format!("reader of rt/lowstate: {e:?}")))?;
        let writer = participant
            .create_publisher(&qos)
            .map_err(|e| err(format!("publisher: {e:?}")))?
            .create_datawriter_no_key::<Payload, Raw>(&cmd, None)
            .map_err(|e| err(format!("writer of rt/lowcmd: {e:?}")))?;
        Ok(Self {
            _participant: participant,
            reader,
            writer,
            writers: BTreeSet::new(),
        })
    }

    /// The newest state payload that arrived since the last call (older ones are dropped; the
    /// writer of each is remembered, [`Link::writers`]).
    pub fn newest(&mut self) -> Option<Vec<u8>> {
        let mut last = None;
        while let Ok(Some(s)) = self.reader.take_next_sample() {
            self.writers
                .insert(s.sample_info().writer_guid().to_bytes());
            last = Some(s.into_value().0);
        }
        last
    }

    /// The writers (GUIDs) states have come from so far.
    pub fn writers(&self) -> &BTreeSet<[u8; 16]> {
        &self.writers
    }

    /// Publishes one command payload.
    pub fn send(&self, payload: Vec<u8>) -> Result<(), String> {
        self.writer
            .write(Payload(payload), None)
            .map_err(|e| format!("{e:?}"))
    }
}
