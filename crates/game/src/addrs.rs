//! The machine's own addresses and name (issue 19): what `playsafe play --bind 0.0.0.0` prints
//! as the URLs to open, and the `Host` names [`crate::access::Access`] accepts for such a bind.

use std::ffi::CStr;
use std::net::{IpAddr, Ipv4Addr, Ipv6Addr};

/// The addresses of the machine's network interfaces that are up (`getifaddrs`), IPv4 first,
/// without duplicates; link-local IPv6 addresses are left out (a URL needs a zone for them).
pub fn interface_addresses() -> Vec<IpAddr> {
    let mut out = Vec::new();
    let mut list: *mut libc::ifaddrs = std::ptr::null_mut();
    // SAFETY: getifaddrs fills `list` with a linked list that we only read and then free with
    // freeifaddrs; every pointer is checked for null before it is dereferenced.
    unsafe {
        if libc::getifaddrs(&mut list) != 0 {
            return out;
        }
        let mut cur = list;
        while !cur.is_null() {
            let ifa = &*cur;
            let up = ifa.ifa_flags & (libc::IFF_UP as libc::c_uint) != 0;
            if up && !ifa.ifa_addr.is_null() {
                match i32::from((*ifa.ifa_addr).sa_family) {
                    libc::AF_INET => {
                        let sa = &*(ifa.ifa_addr as *const libc::sockaddr_in);
                        out.push(IpAddr::V4(Ipv4Addr::from(u32::from_be(sa.sin_addr.s_addr))));
                    }
                    libc::AF_INET6 => {
                        let sa = &*(ifa.ifa_addr as *const libc::sockaddr_in6);
                        let v6 = Ipv6Addr::from(sa.sin6_addr.s6_addr);
                        if v6.segments()[0] & 0xffc0 != 0xfe80 {
                            out.push(IpAddr::V6(v6));
                        }
                    }
                    _ => {}
                }
            }
            cur = ifa.ifa_next;
        }
        libc::freeifaddrs(list);
    }
    out.sort_by_key(|a| (a.is_ipv6(), !a.is_loopback(), *a));
    out.dedup();
    out
}

/// The machine's host name (`gethostname`), if it has one.
pub fn host_name() -> Option<String> {
    let mut buf = [0 as libc::c_char; 256];
    // SAFETY: the buffer is writable for its length; gethostname NUL-terminates on success
    // when the name fits, and the last byte is forced to NUL below in any case.
    let ok = unsafe { libc::gethostname(buf.as_mut_ptr(), buf.len() - 1) } == 0;
    buf[buf.len() - 1] = 0;
    if !ok {
        return None;
    }
    // SAFETY: NUL-terminated within the buffer (above).
    let name = unsafe { CStr::from_ptr(buf.as_ptr()) }
        .to_string_lossy()
        .into_owned();
    (!name.is_empty()).then_some(name)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_machine_has_a_loopback_address_and_a_name() {
        let a = interface_addresses();
        assert!(a.iter().any(|a| a.is_loopback()), "{a:?}");
        assert!(host_name().is_some());
    }
}
