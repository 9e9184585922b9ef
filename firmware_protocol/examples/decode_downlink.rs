//! Decodes answers a drone sends back (arm answer, supervisor state, log data, console
//! text) and shows how bad bytes are reported.
//!
//! `cargo run -p firmware_protocol --example decode_downlink`

use firmware_protocol::wire::{Downlink, LogType};

pub fn main() {
    let answers: [&[u8]; 4] = [
        // Supervisor arm answer `[0x81, success, is_armed]` on 9:1.
        &[0x9D, 0x81, 0x01, 0x01],
        // Supervisor state bitfield `[0x8C, u16]` on 9:0: armed and flying.
        &[0x9C, 0x8C, 0x12, 0x00],
        // Log block 1 at t = 123456 ms with a float and a uint16.
        &[
            0x5E, 0x01, 0x40, 0xE2, 0x01, 0x00, 0x00, 0x80, 0x3F, 0x93, 0x0F,
        ],
        // Console text.
        b"\x0cok\n",
    ];
    for bytes in answers {
        match Downlink::parse(bytes) {
            Ok(Downlink::ArmAnswer(a)) => {
                println!("arm answer: success {}, armed {}", a.success, a.armed)
            }
            Ok(Downlink::SupervisorState(s)) => {
                println!("supervisor state: {:?}", s.flag_names().collect::<Vec<_>>())
            }
            Ok(Downlink::LogData(d)) => {
                // The layout is the one the block was created with.
                let values = d
                    .decode(&[LogType::Float, LogType::U16])
                    .expect("layout fits");
                println!(
                    "log block {} at {} ms: {values:?}",
                    d.block_id, d.timestamp_ms
                );
            }
            Ok(Downlink::Console { text }) => {
                println!("console: {:?}", String::from_utf8_lossy(&text))
            }
            Ok(other) => println!("{}", other.kind()),
            Err(e) => println!("bad packet: {e}"),
        }
    }

    // A truncated arm answer: the error names the radio-byte offset where it ended.
    let err = Downlink::parse(&[0x9D, 0x81, 0x01]).unwrap_err();
    println!("truncated: {err} (offset {})", err.offset());
    assert_eq!(err.offset(), 3);
}
