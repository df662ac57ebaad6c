//! One owner at a time: which host the edge obeys, and when it stops obeying it.
//!
//! The rule: the owner is the host that claimed the robot (`Action::Claim`) while it had none.
//! A claim needs a live host liveliness token, and ownership lapses when the owner's token
//! goes, or on `Action::Release`. Commands from any other host are rejected with the owner
//! named; `Stop` is accepted from anyone (the node does not ask this module about it).
//!
//! Tokens: a host declares either `pillow/<robot>/alive/host/<host-id>` (a *named* token, which
//! says which host is alive: preferred) or the plain `pillow/<robot>/alive/host` (anonymous: any
//! number of hosts may declare it, so it cannot say which one left). An owner that has a named
//! token loses ownership when that token goes; an owner known only by anonymous tokens loses it
//! when no anonymous token remains. The node feeds this module the token keys it sees appear,
//! and after every disappearance the authoritative set of live keys (a liveliness query),
//! because several sessions may declare the same anonymous key. Pure state: no I/O.

use pillow_protocol::edge_to_host::RejectReason;
use pillow_protocol::keys::{HostId, RobotId, Role};
use std::collections::BTreeSet;

/// Who owns the robot, and the host tokens that are alive.
#[derive(Debug, Clone, PartialEq)]
pub struct Ownership {
    anonymous_key: String,
    named_prefix: String,
    owner: Option<HostId>,
    /// The owner has been seen with a named token: only that token keeps it the owner.
    owner_named: bool,
    live: BTreeSet<String>,
}

/// The owner lost the robot.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Lapsed {
    pub host: HostId,
    pub why: String,
}

impl Ownership {
    pub fn new(robot: &RobotId) -> Ownership {
        let anonymous_key = robot.alive(Role::Host);
        Ownership {
            named_prefix: format!("{anonymous_key}/"),
            anonymous_key,
            owner: None,
            owner_named: false,
            live: BTreeSet::new(),
        }
    }

    /// The liveliness pattern covering the anonymous and the named host tokens.
    pub fn token_pattern(robot: &RobotId) -> String {
        format!("{}/**", robot.alive(Role::Host))
    }

    /// The named token key a host should declare: `pillow/<robot>/alive/host/<host-id>`.
    pub fn named_token_key(robot: &RobotId, host: &HostId) -> String {
        format!("{}/{}", robot.alive(Role::Host), host.as_str())
    }

    pub fn owner(&self) -> Option<&HostId> {
        self.owner.as_ref()
    }

    fn named_key(&self, host: &HostId) -> String {
        format!("{}{}", self.named_prefix, host.as_str())
    }

    fn has_named_token(&self, host: &HostId) -> bool {
        self.live.contains(&self.named_key(host))
    }

    fn has_anonymous_token(&self) -> bool {
        self.live.contains(&self.anonymous_key)
    }

    /// Is `key` a host token of this robot?
    fn is_host_key(&self, key: &str) -> bool {
        key == self.anonymous_key
            || key
                .strip_prefix(&self.named_prefix)
                .is_some_and(|id| HostId::new(id).is_ok())
    }

    /// Does `host` have a token the rule can follow?
    pub fn has_token_for(&self, host: &HostId) -> bool {
        self.has_named_token(host) || self.has_anonymous_token()
    }

    /// A claim: accepted when the robot has no owner (or `host` already owns it) and `host`
    /// has a live token. `Ok(true)` when `host` became the owner now.
    pub fn claim(&mut self, host: &HostId) -> Result<bool, RejectReason> {
        match &self.owner {
            Some(owner) if owner == host => Ok(false),
            Some(owner) => Err(RejectReason::NotOwner {
                owner: Some(owner.clone()),
            }),
            None if !self.has_token_for(host) => Err(RejectReason::NotReady(format!(
                "no liveliness token for host {host}: declare {}{host} (or {}) before claiming",
                self.named_prefix, self.anonymous_key
            ))),
            None => {
                self.owner_named = self.has_named_token(host);
                self.owner = Some(host.clone());
                Ok(true)
            }
        }
    }

    /// A release: only the owner may give the robot up.
    pub fn release(&mut self, host: &HostId) -> Result<(), RejectReason> {
        match &self.owner {
            Some(owner) if owner == host => {
                self.owner = None;
                self.owner_named = false;
                Ok(())
            }
            other => Err(RejectReason::NotOwner { owner: other.clone() }),
        }
    }

    /// May `sender` command the robot?
    pub fn authorize(&self, sender: &HostId) -> Result<(), RejectReason> {
        match &self.owner {
            Some(owner) if owner == sender => Ok(()),
            other => Err(RejectReason::NotOwner { owner: other.clone() }),
        }
    }

    /// A host token appeared.
    pub fn token_alive(&mut self, key: &str) {
        if self.is_host_key(key) {
            self.live.insert(key.to_owned());
            if let Some(owner) = &self.owner
                && key == self.named_key(owner)
            {
                self.owner_named = true;
            }
        }
    }

    /// A host token disappeared (before the authoritative set arrives).
    pub fn token_gone(&mut self, key: &str) -> Option<Lapsed> {
        // A named key is one host's: gone is gone. An anonymous key may still be held by
        // another session, which the next `set_live_tokens` will tell.
        if key != self.anonymous_key {
            self.live.remove(key);
        }
        self.check_owner()
    }

    /// The tokens alive now (a liveliness query's answer): replaces what was known.
    pub fn set_live_tokens<'k>(&mut self, keys: impl IntoIterator<Item = &'k str>) -> Option<Lapsed> {
        self.live = keys
            .into_iter()
            .filter(|k| self.is_host_key(k))
            .map(str::to_owned)
            .collect();
        self.check_owner()
    }

    fn check_owner(&mut self) -> Option<Lapsed> {
        let owner = self.owner.clone()?;
        if self.owner_named && !self.has_named_token(&owner) {
            // fall through: its own token is gone
        } else if self.has_token_for(&owner) {
            if self.has_named_token(&owner) {
                self.owner_named = true;
            }
            return None;
        }
        self.owner = None;
        self.owner_named = false;
        Some(Lapsed {
            why: format!("host {owner}'s liveliness token is gone"),
            host: owner,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn robot() -> RobotId {
        RobotId::new("r1").unwrap()
    }
    fn host(id: &str) -> HostId {
        HostId::new(id).unwrap()
    }

    #[test]
    fn first_claim_wins_and_others_are_told_who_owns() {
        let mut o = Ownership::new(&robot());
        let (a, b) = (host("host-a"), host("host-b"));
        // no token: no claim
        assert!(matches!(o.claim(&a), Err(RejectReason::NotReady(s)) if s.contains("alive/host/host-a")));
        o.token_alive("pillow/r1/alive/host/host-a");
        o.token_alive("pillow/r1/alive/host/host-b");
        o.token_alive("pillow/other/alive/host/x"); // another robot's: ignored
        assert_eq!(o.claim(&a), Ok(true));
        assert_eq!(o.claim(&a), Ok(false));
        assert_eq!(
            o.claim(&b),
            Err(RejectReason::NotOwner {
                owner: Some(a.clone())
            })
        );
        assert!(o.authorize(&a).is_ok());
        assert_eq!(
            o.authorize(&b),
            Err(RejectReason::NotOwner {
                owner: Some(a.clone())
            })
        );
        assert_eq!(
            o.release(&b),
            Err(RejectReason::NotOwner {
                owner: Some(a.clone())
            })
        );
        o.release(&a).unwrap();
        assert_eq!(o.owner(), None);
        assert_eq!(o.authorize(&a), Err(RejectReason::NotOwner { owner: None }));
        assert_eq!(o.claim(&b), Ok(true));
    }

    #[test]
    fn a_named_owner_lapses_when_its_token_goes() {
        let mut o = Ownership::new(&robot());
        let (a, b) = (host("host-a"), host("host-b"));
        o.token_alive("pillow/r1/alive/host/host-a");
        o.token_alive("pillow/r1/alive/host/host-b");
        o.token_alive("pillow/r1/alive/host");
        o.claim(&a).unwrap();
        assert_eq!(o.token_gone("pillow/r1/alive/host/host-b"), None);
        let lapsed = o.token_gone("pillow/r1/alive/host/host-a").unwrap();
        assert_eq!(lapsed.host, a);
        assert!(lapsed.why.contains("host-a"));
        assert_eq!(o.owner(), None);
        assert!(o.claim(&b).is_ok());
    }

    #[test]
    fn an_anonymous_owner_lapses_when_no_anonymous_token_remains() {
        let mut o = Ownership::new(&robot());
        let a = host("host-a");
        o.set_live_tokens(["pillow/r1/alive/host"]);
        o.claim(&a).unwrap();
        // a Delete for the shared key, but the query says another session still holds it
        assert_eq!(o.token_gone("pillow/r1/alive/host"), None);
        assert_eq!(o.set_live_tokens(["pillow/r1/alive/host"]), None);
        assert_eq!(o.owner(), Some(&a));
        let lapsed = o.set_live_tokens(std::iter::empty()).unwrap();
        assert_eq!(lapsed.host, a);
        assert_eq!(o.owner(), None);
        // keys that are not host tokens of this robot are ignored
        o.set_live_tokens(["pillow/r1/alive/edge", "pillow/r1/alive/host/bad id"]);
        assert!(!o.has_token_for(&a));
    }
}
