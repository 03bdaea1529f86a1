//! Property tests of the protocol decoder: malformed, truncated, corrupted,
//! replayed and out-of-order messages are rejected, and nothing panics.

use haptic_loop::device::{DeviceSample, HapticDevice, RobotSample};
use haptic_loop::pose::Twist;
use haptic_loop::protocol::{
    crc32, encode_device_state, encode_robot_state, Decoder, Kind, ProtocolError, HEADER_LEN,
    MAX_MESSAGE_LEN,
};
use haptic_loop::udp::UdpDevice;
use nalgebra::{Isometry3, Vector3};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

fn device_message(rng: &mut ChaCha8Rng, seq: u64) -> Vec<u8> {
    let mut v = |s: f64| Vector3::new(rng.gen(), rng.gen(), rng.gen()) * s;
    let sample = DeviceSample {
        pose: Isometry3::new(v(0.5), v(3.0)),
        twist: Twist::new(v(1.0), v(1.0)),
        buttons: 3,
        stamp_ns: 0,
    };
    let mut buf = [0u8; MAX_MESSAGE_LEN];
    let n = encode_device_state(&mut buf, seq, seq * 1000, &sample).unwrap();
    buf[..n].to_vec()
}

/// Every decoder entry point on `bytes`; must return, never panic.
fn decode_all(bytes: &[u8]) -> [bool; 4] {
    [
        Decoder::new(Kind::DeviceState).device_state(bytes).is_ok(),
        Decoder::new(Kind::DeviceCommand)
            .device_command(bytes)
            .is_ok(),
        Decoder::new(Kind::RobotState).robot_state(bytes).is_ok(),
        Decoder::new(Kind::RobotCommand)
            .robot_command(bytes)
            .is_ok(),
    ]
}

#[test]
fn random_bytes_are_rejected_without_panicking() {
    let mut rng = ChaCha8Rng::seed_from_u64(1);
    for _ in 0..20_000 {
        let n = rng.gen_range(0..600);
        let bytes: Vec<u8> = (0..n).map(|_| rng.gen()).collect();
        assert_eq!(decode_all(&bytes), [false; 4]);
    }
    // random payloads behind a valid header and checksum: decoded or rejected, never a panic,
    // and whatever is accepted is finite
    for _ in 0..20_000 {
        let mut m = device_message(&mut rng, 1);
        let len = m.len();
        for b in &mut m[HEADER_LEN..len - 4] {
            if rng.gen_bool(0.3) {
                *b = rng.gen();
            }
        }
        let crc = crc32(&m[..len - 4]);
        m[len - 4..].copy_from_slice(&crc.to_le_bytes());
        if let Ok(msg) = Decoder::new(Kind::DeviceState).device_state(&m) {
            assert!(msg.body.twist.is_finite());
            assert!((msg.body.pose.rotation.norm() - 1.0).abs() < 1e-9);
        }
    }
}

#[test]
fn truncated_and_extended_messages_are_rejected() {
    let mut rng = ChaCha8Rng::seed_from_u64(2);
    let m = device_message(&mut rng, 1);
    for n in 0..m.len() {
        assert!(
            Decoder::new(Kind::DeviceState)
                .device_state(&m[..n])
                .is_err(),
            "prefix {n}"
        );
    }
    let mut longer = m.clone();
    longer.push(0);
    assert!(matches!(
        Decoder::new(Kind::DeviceState).device_state(&longer),
        Err(ProtocolError::BadLength { .. })
    ));
    assert!(Decoder::new(Kind::DeviceState).device_state(&m).is_ok());
}

#[test]
fn every_single_bit_flip_is_caught() {
    let mut rng = ChaCha8Rng::seed_from_u64(3);
    let m = device_message(&mut rng, 1);
    for bit in 0..m.len() * 8 {
        let mut c = m.clone();
        c[bit / 8] ^= 1 << (bit % 8);
        assert!(
            Decoder::new(Kind::DeviceState).device_state(&c).is_err(),
            "bit {bit}"
        );
    }
}

#[test]
fn replayed_and_out_of_order_messages_are_rejected() {
    let mut rng = ChaCha8Rng::seed_from_u64(4);
    let mut d = Decoder::new(Kind::DeviceState);
    let m5 = device_message(&mut rng, 5);
    let m3 = device_message(&mut rng, 3);
    let m9 = device_message(&mut rng, 9);
    assert!(d.device_state(&m5).is_ok());
    assert_eq!(
        d.device_state(&m5).unwrap_err(),
        ProtocolError::StaleSequence { got: 5, last: 5 }
    );
    assert!(matches!(
        d.device_state(&m3),
        Err(ProtocolError::StaleSequence { .. })
    ));
    assert!(d.device_state(&m9).is_ok());
    assert!(d.device_state(&m5).is_err());
    d.reset();
    assert!(d.device_state(&m3).is_ok());
    // a message of another kind is not taken for this stream
    let mut buf = [0u8; MAX_MESSAGE_LEN];
    let n = encode_robot_state(&mut buf, 100, 0, &RobotSample::default()).unwrap();
    assert!(matches!(
        d.device_state(&buf[..n]),
        Err(ProtocolError::UnexpectedKind { .. })
    ));
}

#[test]
fn header_fields_are_checked() {
    let mut rng = ChaCha8Rng::seed_from_u64(5);
    let m = device_message(&mut rng, 1);
    let fix = |mut c: Vec<u8>| {
        let len = c.len();
        let crc = crc32(&c[..len - 4]);
        c[len - 4..].copy_from_slice(&crc.to_le_bytes());
        c
    };
    let mut c = m.clone();
    c[4] = 2;
    assert_eq!(
        Decoder::new(Kind::DeviceState)
            .device_state(&fix(c))
            .unwrap_err(),
        ProtocolError::UnsupportedVersion(2)
    );
    let mut c = m.clone();
    c[0] = b'X';
    assert_eq!(
        Decoder::new(Kind::DeviceState)
            .device_state(&fix(c))
            .unwrap_err(),
        ProtocolError::BadMagic
    );
    let mut c = m.clone();
    c[5] = 9;
    assert_eq!(
        Decoder::new(Kind::DeviceState)
            .device_state(&fix(c))
            .unwrap_err(),
        ProtocolError::UnknownKind(9)
    );
    let mut c = m.clone();
    c[HEADER_LEN..HEADER_LEN + 8].copy_from_slice(&f64::NAN.to_le_bytes());
    assert_eq!(
        Decoder::new(Kind::DeviceState)
            .device_state(&fix(c))
            .unwrap_err(),
        ProtocolError::NonFinite
    );
    let mut c = m;
    c[HEADER_LEN + 24..HEADER_LEN + 32].copy_from_slice(&2.0f64.to_le_bytes());
    assert!(matches!(
        Decoder::new(Kind::DeviceState)
            .device_state(&fix(c))
            .unwrap_err(),
        ProtocolError::NotUnitQuaternion(_)
    ));
}

#[test]
fn udp_device_takes_the_latest_valid_state_over_loopback() {
    let driver = std::net::UdpSocket::bind("127.0.0.1:0").unwrap();
    let mut device =
        UdpDevice::new("127.0.0.1:0".parse().unwrap(), driver.local_addr().unwrap()).unwrap();
    let to = device.local_addr().unwrap();
    let mut rng = ChaCha8Rng::seed_from_u64(6);
    let good = device_message(&mut rng, 2);
    driver.send_to(&good, to).unwrap();
    driver.send_to(&good, to).unwrap(); // replay
    driver.send_to(&device_message(&mut rng, 1), to).unwrap(); // out of order
    driver.send_to(&[1, 2, 3], to).unwrap(); // garbage
    let mut got = DeviceSample::default();
    for _ in 0..200 {
        got = device.read(42);
        if device.stats().received >= 4 {
            break;
        }
        std::thread::sleep(std::time::Duration::from_millis(5));
    }
    assert_eq!(device.stats().received, 4);
    assert_eq!(device.stats().accepted, 1);
    assert_eq!(got.stamp_ns, 42);
    assert_eq!(got.buttons, 3);
    // the command goes back to the driver as a device command message
    device.command(&haptic_loop::pose::Wrench::ZERO, 43);
    let mut buf = [0u8; 1024];
    driver
        .set_read_timeout(Some(std::time::Duration::from_secs(5)))
        .unwrap();
    let (n, _) = driver.recv_from(&mut buf).unwrap();
    let m = Decoder::new(Kind::DeviceCommand)
        .device_command(&buf[..n])
        .unwrap();
    assert_eq!((m.sequence, m.timestamp_ns), (1, 43));
}
