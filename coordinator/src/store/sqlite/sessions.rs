//! Dashboard sessions on SQLite.

use rusqlite::{OptionalExtension, params};

use super::SqliteQueue;
use crate::store::{Session, StoreError};

impl SqliteQueue {
    pub fn create_session(&mut self, s: &Session) -> Result<(), StoreError> {
        self.db.execute(
            "INSERT INTO sessions (id, csrf, created, expires, credential)
             VALUES (?1, ?2, ?3, ?4, ?5)",
            params![s.id, s.csrf, s.created, s.expires, s.credential],
        )?;
        Ok(())
    }

    pub fn session(&self, id: &str, now: f64) -> Result<Option<Session>, StoreError> {
        Ok(self
            .db
            .query_row(
                "SELECT id, csrf, created, expires, credential FROM sessions
                 WHERE id = ?1 AND expires > ?2",
                params![id, now],
                |r| {
                    Ok(Session {
                        id: r.get(0)?,
                        csrf: r.get(1)?,
                        created: r.get(2)?,
                        expires: r.get(3)?,
                        credential: r.get(4)?,
                    })
                },
            )
            .optional()?)
    }

    pub fn delete_session(&mut self, id: &str) -> Result<(), StoreError> {
        self.db
            .execute("DELETE FROM sessions WHERE id = ?1", params![id])?;
        Ok(())
    }
}
