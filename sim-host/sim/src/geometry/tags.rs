//! Sets of [`Tag`]s: which kinds of primitive a query (ray cast, overlap search) may see.

use super::Tag;

/// A set of [`Tag`]s, stored as a bit mask (one bit per variant; no allocation, `Copy`).
///
/// ```
/// use ramm_sim::geometry::{Tag, TagSet};
/// let scan = TagSet::ALL.without(Tag::MovingCylinder).without(Tag::Robot);
/// assert!(scan.contains(Tag::Floor) && !scan.contains(Tag::Robot));
/// ```
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct TagSet(u8);

impl TagSet {
    /// Every tag, the floor included.
    pub const ALL: TagSet = TagSet(
        Self::bit(Tag::Floor)
            | Self::bit(Tag::Wall)
            | Self::bit(Tag::Obstacle)
            | Self::bit(Tag::MovingCylinder)
            | Self::bit(Tag::Table)
            | Self::bit(Tag::Cube)
            | Self::bit(Tag::Robot),
    );
    /// No tag.
    pub const NONE: TagSet = TagSet(0);

    const fn bit(tag: Tag) -> u8 {
        1 << (tag as u8)
    }
    /// The set holding only `tag`.
    pub const fn only(tag: Tag) -> TagSet {
        TagSet(Self::bit(tag))
    }
    /// This set plus `tag`.
    #[must_use]
    pub const fn with(self, tag: Tag) -> TagSet {
        TagSet(self.0 | Self::bit(tag))
    }
    /// This set minus `tag`.
    #[must_use]
    pub const fn without(self, tag: Tag) -> TagSet {
        TagSet(self.0 & !Self::bit(tag))
    }
    /// Whether `tag` is in the set.
    pub const fn contains(self, tag: Tag) -> bool {
        self.0 & Self::bit(tag) != 0
    }
}

impl Default for TagSet {
    /// [`TagSet::ALL`].
    fn default() -> Self {
        TagSet::ALL
    }
}
