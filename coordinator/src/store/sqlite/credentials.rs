//! Named credentials on SQLite ([`crate::store::credential`]).

use rusqlite::{OptionalExtension, TransactionBehavior, params};

use super::SqliteQueue;
use crate::store::StoreError;
use crate::store::credential::{Added, Credential, CredentialKind, CredentialRecord};

impl SqliteQueue {
    /// Stores a credential for `name` unless it has a live one (or, with
    /// `never_issued`, had any).
    pub fn add_credential(
        &mut self,
        kind: CredentialKind,
        name: &str,
        hash: &str,
        (now, never_issued): (f64, bool),
    ) -> Result<Added, StoreError> {
        let tx = self
            .db
            .transaction_with_behavior(TransactionBehavior::Immediate)?;
        let existing: Option<bool> = tx
            .query_row(
                "SELECT MAX(revoked IS NULL) FROM credentials WHERE kind = ?1 AND name = ?2",
                params![kind.as_str(), name],
                |r| r.get(0),
            )
            .optional()?
            .flatten();
        match existing {
            Some(true) => return Ok(Added::Live),
            Some(false) if never_issued => return Ok(Added::Revoked),
            _ => {}
        }
        tx.execute(
            "INSERT INTO credentials (hash, kind, name, created) VALUES (?1, ?2, ?3, ?4)",
            params![hash, kind.as_str(), name, now],
        )?;
        tx.commit()?;
        Ok(Added::Added)
    }

    /// Revokes `name`'s live credential of `kind`; whether it had one.
    pub fn revoke_credential(
        &mut self,
        kind: CredentialKind,
        name: &str,
        now: f64,
    ) -> Result<bool, StoreError> {
        Ok(self.db.execute(
            "UPDATE credentials SET revoked = ?3
             WHERE kind = ?1 AND name = ?2 AND revoked IS NULL",
            params![kind.as_str(), name, now],
        )? > 0)
    }

    /// The live credential whose token hashes to `hash`.
    pub fn credential(&self, hash: &str) -> Result<Option<Credential>, StoreError> {
        Ok(self
            .db
            .prepare_cached(
                "SELECT kind, name FROM credentials WHERE hash = ?1 AND revoked IS NULL",
            )?
            .query_row(params![hash], |r| {
                Ok(Credential {
                    kind: CredentialKind::of(&r.get::<_, String>(0)?),
                    name: r.get(1)?,
                })
            })
            .optional()?)
    }

    /// Every credential ever issued.
    pub fn credentials(&self) -> Result<Vec<CredentialRecord>, StoreError> {
        let mut q = self.db.prepare(
            "SELECT kind, name, created, revoked FROM credentials ORDER BY kind, name, created",
        )?;
        let rows = q.query_map([], |r| {
            Ok(CredentialRecord {
                kind: CredentialKind::of(&r.get::<_, String>(0)?),
                name: r.get(1)?,
                created: r.get(2)?,
                revoked: r.get(3)?,
            })
        })?;
        Ok(rows.collect::<Result<_, _>>()?)
    }
}
