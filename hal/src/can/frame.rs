//! [`CanFrame`]: a classic CAN frame for no_std use (the virtual bus, tests, MCUs).

use embedded_can::{Frame, Id};

/// A classic CAN 2.0 frame: identifier, 0–8 data bytes or a remote request.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct CanFrame {
    id: Id,
    remote: bool,
    dlc: u8,
    data: [u8; 8],
}

impl CanFrame {
    /// A copy of any other [`Frame`].
    pub fn from_frame<F: Frame>(f: &F) -> Self {
        let mut data = [0u8; 8];
        let src = f.data();
        let n = src.len().min(8);
        if let (Some(d), Some(s)) = (data.get_mut(..n), src.get(..n)) {
            d.copy_from_slice(s);
        }
        Self { id: f.id(), remote: f.is_remote_frame(), dlc: f.dlc().min(8) as u8, data }
    }

    /// This frame as another [`Frame`] type.
    pub fn to_frame<F: Frame>(&self) -> Option<F> {
        if self.remote {
            F::new_remote(self.id, self.dlc as usize)
        } else {
            F::new(self.id, self.data())
        }
    }
}

impl Frame for CanFrame {
    fn new(id: impl Into<Id>, data: &[u8]) -> Option<Self> {
        if data.len() > 8 {
            return None;
        }
        let mut d = [0u8; 8];
        d.get_mut(..data.len())?.copy_from_slice(data);
        Some(Self { id: id.into(), remote: false, dlc: data.len() as u8, data: d })
    }

    fn new_remote(id: impl Into<Id>, dlc: usize) -> Option<Self> {
        if dlc > 8 {
            return None;
        }
        Some(Self { id: id.into(), remote: true, dlc: dlc as u8, data: [0; 8] })
    }

    fn is_extended(&self) -> bool {
        matches!(self.id, Id::Extended(_))
    }

    fn is_remote_frame(&self) -> bool {
        self.remote
    }

    fn id(&self) -> Id {
        self.id
    }

    fn dlc(&self) -> usize {
        self.dlc as usize
    }

    fn data(&self) -> &[u8] {
        if self.remote { &[] } else { self.data.get(..self.dlc as usize).unwrap_or(&[]) }
    }
}
