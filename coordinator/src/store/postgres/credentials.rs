//! Named credentials on PostgreSQL ([`crate::store::credential`]).

use super::{PostgresStore, transaction};
use crate::store::StoreError;
use crate::store::credential::{Added, Credential, CredentialKind, CredentialRecord};

impl PostgresStore {
    pub(super) async fn add_credential(
        &self,
        kind: CredentialKind,
        name: &str,
        hash: &str,
        (now, never_issued): (f64, bool),
    ) -> Result<Added, StoreError> {
        transaction!(self, |tx| {
            // Two registrations of one name at once: the index of live
            // names lets one insert, and the other's insert does nothing.
            let existing: Option<bool> = tx
                .query_one(
                    "SELECT bool_or(revoked IS NULL) FROM credentials
                     WHERE kind = $1 AND name = $2",
                    &[&kind.as_str(), &name],
                )
                .await?
                .get(0);
            match existing {
                Some(true) => Added::Live,
                Some(false) if never_issued => Added::Revoked,
                _ => {
                    let inserted = tx
                        .execute(
                            "INSERT INTO credentials (hash, kind, name, created)
                             VALUES ($1, $2, $3, $4) ON CONFLICT DO NOTHING",
                            &[&hash, &kind.as_str(), &name, &now],
                        )
                        .await?;
                    if inserted == 0 {
                        Added::Live
                    } else {
                        Added::Added
                    }
                }
            }
        })
    }

    pub(super) async fn revoke_credential(
        &self,
        kind: CredentialKind,
        name: &str,
        now: f64,
    ) -> Result<bool, StoreError> {
        let client = self.pool.get().await?;
        Ok(client
            .execute(
                "UPDATE credentials SET revoked = $3
                 WHERE kind = $1 AND name = $2 AND revoked IS NULL",
                &[&kind.as_str(), &name, &now],
            )
            .await?
            > 0)
    }

    pub(super) async fn credential(&self, hash: &str) -> Result<Option<Credential>, StoreError> {
        let client = self.pool.get().await?;
        let statement = client
            .prepare_cached(
                "SELECT kind, name FROM credentials WHERE hash = $1 AND revoked IS NULL",
            )
            .await?;
        Ok(client
            .query_opt(&statement, &[&hash])
            .await?
            .map(|r| Credential {
                kind: CredentialKind::of(r.get(0)),
                name: r.get(1),
            }))
    }

    pub(super) async fn credentials(&self) -> Result<Vec<CredentialRecord>, StoreError> {
        let client = self.pool.get().await?;
        Ok(client
            .query(
                "SELECT kind, name, created, revoked FROM credentials
                 ORDER BY kind, name COLLATE \"C\", created",
                &[],
            )
            .await?
            .iter()
            .map(|r| CredentialRecord {
                kind: CredentialKind::of(r.get(0)),
                name: r.get(1),
                created: r.get(2),
                revoked: r.get(3),
            })
            .collect())
    }
}
