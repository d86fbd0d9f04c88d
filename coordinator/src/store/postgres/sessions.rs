//! Dashboard sessions on PostgreSQL: single statements, so any replica
//! sees a sign-in or sign-out the moment it commits.

use super::PostgresStore;
use crate::store::{Session, StoreError};

impl PostgresStore {
    pub(super) async fn create_session(&self, s: &Session) -> Result<(), StoreError> {
        self.retrying(|client| async move {
            client
                .execute(
                    "INSERT INTO sessions (id, csrf, created, expires, credential)
                     VALUES ($1, $2, $3, $4, $5)",
                    &[&s.id, &s.csrf, &s.created, &s.expires, &s.credential],
                )
                .await?;
            Ok(())
        })
        .await
    }

    pub(super) async fn session(&self, id: &str, now: f64) -> Result<Option<Session>, StoreError> {
        let client = self.pool.get().await?;
        let statement = client
            .prepare_cached(
                "SELECT id, csrf, created, expires, credential FROM sessions
                 WHERE id = $1 AND expires > $2",
            )
            .await?;
        let row = client.query_opt(&statement, &[&id, &now]).await?;
        Ok(row.map(|r| Session {
            id: r.get(0),
            csrf: r.get(1),
            created: r.get(2),
            expires: r.get(3),
            credential: r.get(4),
        }))
    }

    pub(super) async fn delete_session(&self, id: &str) -> Result<(), StoreError> {
        self.retrying(|client| async move {
            client
                .execute("DELETE FROM sessions WHERE id = $1", &[&id])
                .await?;
            Ok(())
        })
        .await
    }
}
