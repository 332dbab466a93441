//! Datagram transports: a UDP socket for sessions, an in-memory one driven by a
//! [`MockClock`] for tests and replays.
//!
//! The engine sleeps in [`Transport::wait`], which returns as soon as a datagram arrives, so a
//! packet's receipt time is taken when it arrives, not when the engine next looks.

use super::clock::{Clock, MockClock};
use std::collections::VecDeque;
use std::io;
use std::net::{SocketAddr, UdpSocket};
use std::rc::Rc;

/// A datagram received: its length in the buffer and its source.
pub type Datagram = (usize, SocketAddr);

/// Where datagrams come from and go to.
pub trait Transport {
    /// Wait at most `timeout_ns` for a datagram (0: only look) and copy it into `buf`.
    /// `Ok(None)` when none arrived.
    fn wait(&mut self, buf: &mut [u8], timeout_ns: u64) -> io::Result<Option<Datagram>>;

    /// Send one datagram.
    fn send_to(&mut self, bytes: &[u8], to: SocketAddr) -> io::Result<()>;
}

/// A nonblocking UDP socket; waits are `ppoll` with a nanosecond timeout on Linux.
#[derive(Debug)]
pub struct UdpTransport {
    socket: UdpSocket,
}

impl UdpTransport {
    /// Wrap a bound socket (made nonblocking).
    pub fn new(socket: UdpSocket) -> io::Result<Self> {
        socket.set_nonblocking(true)?;
        Ok(Self { socket })
    }

    /// The socket.
    pub fn socket(&self) -> &UdpSocket {
        &self.socket
    }

    fn try_recv(&self, buf: &mut [u8]) -> io::Result<Option<Datagram>> {
        match self.socket.recv_from(buf) {
            Ok(d) => Ok(Some(d)),
            Err(e) if quiet(&e) => Ok(None),
            Err(e) => Err(e),
        }
    }

    #[cfg(target_os = "linux")]
    fn poll(&self, timeout_ns: u64) -> io::Result<()> {
        use std::os::fd::AsRawFd;
        let mut fd = libc::pollfd {
            fd: self.socket.as_raw_fd(),
            events: libc::POLLIN,
            revents: 0,
        };
        let ts = libc::timespec {
            tv_sec: (timeout_ns / 1_000_000_000) as libc::time_t,
            tv_nsec: (timeout_ns % 1_000_000_000) as libc::c_long,
        };
        // SAFETY: one valid pollfd, a valid timespec, no signal mask.
        let r = unsafe { libc::ppoll(&mut fd, 1, &ts, std::ptr::null()) };
        if r < 0 {
            let e = io::Error::last_os_error();
            if e.kind() != io::ErrorKind::Interrupted {
                return Err(e);
            }
        }
        Ok(())
    }

    #[cfg(not(target_os = "linux"))]
    fn poll(&self, timeout_ns: u64) -> io::Result<()> {
        let mut b = [0u8; 1];
        self.socket.set_nonblocking(false)?;
        self.socket
            .set_read_timeout(Some(std::time::Duration::from_nanos(timeout_ns.max(1000))))?;
        let r = self.socket.peek_from(&mut b);
        self.socket.set_nonblocking(true)?;
        match r {
            Ok(_) => Ok(()),
            Err(e) if quiet(&e) || e.kind() == io::ErrorKind::TimedOut => Ok(()),
            Err(e) => Err(e),
        }
    }
}

/// Errors that only mean "nothing to read now": an empty queue, a signal, or an ICMP error
/// from a peer that went away.
fn quiet(e: &io::Error) -> bool {
    matches!(
        e.kind(),
        io::ErrorKind::WouldBlock
            | io::ErrorKind::Interrupted
            | io::ErrorKind::ConnectionRefused
            | io::ErrorKind::ConnectionReset
    )
}

impl Transport for UdpTransport {
    fn wait(&mut self, buf: &mut [u8], timeout_ns: u64) -> io::Result<Option<Datagram>> {
        if let Some(d) = self.try_recv(buf)? {
            return Ok(Some(d));
        }
        if timeout_ns == 0 {
            return Ok(None);
        }
        self.poll(timeout_ns)?;
        self.try_recv(buf)
    }

    fn send_to(&mut self, bytes: &[u8], to: SocketAddr) -> io::Result<()> {
        self.socket.send_to(bytes, to).map(|_| ())
    }
}

/// What a scripted peer does with each datagram the engine sends: it returns datagrams to
/// deliver later, each with its arrival time [ns] and source.
pub type Responder = Box<dyn FnMut(u64, &[u8]) -> Vec<(u64, SocketAddr, Vec<u8>)>>;

/// An in-memory transport on a [`MockClock`]: datagrams arrive at scripted times, waiting
/// advances the clock to the next arrival or the timeout, sends are kept.
pub struct MemoryTransport {
    clock: Rc<MockClock>,
    arrivals: VecDeque<(u64, SocketAddr, Vec<u8>)>,
    /// Every datagram sent: time [ns], destination, bytes.
    pub sent: Vec<(u64, SocketAddr, Vec<u8>)>,
    responder: Option<Responder>,
}

impl MemoryTransport {
    /// An empty transport on `clock`.
    pub fn new(clock: Rc<MockClock>) -> Self {
        Self {
            clock,
            arrivals: VecDeque::new(),
            sent: Vec::new(),
            responder: None,
        }
    }

    /// Deliver `bytes` from `from` at time `at` [ns].
    pub fn deliver(&mut self, at: u64, from: SocketAddr, bytes: Vec<u8>) {
        let i = self.arrivals.partition_point(|a| a.0 <= at);
        self.arrivals.insert(i, (at, from, bytes));
    }

    /// Let `r` answer every datagram sent.
    pub fn respond_with(&mut self, r: Responder) {
        self.responder = Some(r);
    }

    /// Datagrams still to arrive.
    pub fn pending(&self) -> usize {
        self.arrivals.len()
    }
}

impl Transport for MemoryTransport {
    fn wait(&mut self, buf: &mut [u8], timeout_ns: u64) -> io::Result<Option<Datagram>> {
        let now = self.clock.now_ns();
        let until = now.saturating_add(timeout_ns);
        match self.arrivals.front() {
            Some(a) if a.0 <= until => {
                self.clock.set(a.0);
                let (_, from, bytes) = self.arrivals.pop_front().expect("front exists");
                let n = bytes.len().min(buf.len());
                buf[..n].copy_from_slice(&bytes[..n]);
                Ok(Some((n, from)))
            }
            _ => {
                self.clock.set(until);
                Ok(None)
            }
        }
    }

    fn send_to(&mut self, bytes: &[u8], to: SocketAddr) -> io::Result<()> {
        let now = self.clock.now_ns();
        self.sent.push((now, to, bytes.to_vec()));
        if let Some(r) = self.responder.as_mut() {
            for (at, from, b) in r(now, bytes) {
                self.deliver(at, from, b);
            }
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn memory_transport_delivers_in_time_order() {
        let clock = Rc::new(MockClock::at(0));
        let mut t = MemoryTransport::new(clock.clone());
        let a: SocketAddr = "127.0.0.1:1".parse().unwrap();
        t.deliver(500, a, vec![2]);
        t.deliver(100, a, vec![1]);
        let mut buf = [0u8; 8];
        assert_eq!(t.wait(&mut buf, 50).unwrap(), None);
        assert_eq!(clock.now_ns(), 50);
        assert_eq!(t.wait(&mut buf, 1000).unwrap(), Some((1, a)));
        assert_eq!((buf[0], clock.now_ns()), (1, 100));
        assert_eq!(t.wait(&mut buf, 1000).unwrap(), Some((1, a)));
        assert_eq!((buf[0], clock.now_ns()), (2, 500));
        assert_eq!(t.pending(), 0);
    }

    #[test]
    fn udp_wait_wakes_on_arrival_and_times_out() {
        let rx = UdpSocket::bind("127.0.0.1:0").unwrap();
        let addr = rx.local_addr().unwrap();
        let mut t = UdpTransport::new(rx).unwrap();
        let mut buf = [0u8; 64];
        let start = std::time::Instant::now();
        assert!(t.wait(&mut buf, 2_000_000).unwrap().is_none());
        assert!(start.elapsed() >= std::time::Duration::from_millis(2));
        let tx = UdpSocket::bind("127.0.0.1:0").unwrap();
        tx.send_to(&[9, 9, 9], addr).unwrap();
        let got = t.wait(&mut buf, 5_000_000_000).unwrap();
        assert_eq!(got, Some((3, tx.local_addr().unwrap())));
    }
}
