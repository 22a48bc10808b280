//! Selecting and opening a SocketCAN bus. This machine's kernel has no AF_CAN: the
//! open must fail with one line saying what and where. Where `can0` exists the
//! test has nothing to check and says so.

use canopen::{Bus, BusError, BusSpec, MemoryHub, SocketCanBus};

/// How a service would map a spec to a backend (a cross-process transport would
/// take the `memory:` arm).
fn open(spec: &str, hub: &MemoryHub) -> Result<Box<dyn Bus>, BusError> {
    Ok(match BusSpec::parse(spec)? {
        BusSpec::SocketCan(iface) => Box::new(SocketCanBus::open(&iface)?),
        BusSpec::Memory(_) => Box::new(hub.port()),
    })
}

#[test]
fn socketcan_open_fails_with_a_clear_error_without_socketcan() {
    let hub = MemoryHub::new();
    match open("socketcan:can0", &hub) {
        Ok(_) => println!("can0 exists here: nothing to check, skipped"),
        Err(e) => {
            let msg = e.to_string();
            println!("{msg}");
            assert!(matches!(e, BusError::Open { .. }), "{e:?}");
            assert!(
                msg.starts_with("socketcan:can0: cannot open CAN interface: "),
                "{msg}"
            );
            assert!(!msg.contains('\n'));
            assert!(!msg.contains("os error"), "{msg}");
            let no_af_can = std::fs::read_to_string("/proc/net/protocols")
                .map(|p| !p.lines().any(|l| l.starts_with("CAN")))
                .unwrap_or(false);
            if no_af_can {
                assert_eq!(
                    msg,
                    "socketcan:can0: cannot open CAN interface: Address family not supported \
                     by protocol (this kernel has no SocketCAN)"
                );
            }
        }
    }
    // An interface name that cannot exist fails the same way, naming it.
    let e = SocketCanBus::open("nosuchcan9").unwrap_err().to_string();
    assert!(
        e.starts_with("socketcan:nosuchcan9: cannot open CAN interface: "),
        "{e}"
    );
}

#[test]
fn memory_spec_selects_the_memory_backend_and_bad_specs_are_named() {
    let hub = MemoryHub::new();
    let mut a = open("memory:winch", &hub).unwrap();
    let mut b = open("memory:winch", &hub).unwrap();
    let f = canopen::sync_frame(None);
    a.send(&f).unwrap();
    assert_eq!(b.recv().unwrap(), Some(f));
    let e = open("can0", &hub).err().unwrap().to_string();
    assert_eq!(
        e,
        "bad CAN bus \"can0\": no ':' (expected socketcan:IFACE or memory:NAME)"
    );
}
