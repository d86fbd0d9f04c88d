//! Schema versions and migrations, the same numbering on both stores.
//!
//! Each database has a `dusk_schema` table with a row per applied
//! migration: its version, and `compatible_from`, the oldest binary schema
//! that can still run on a database at that version. A binary migrates a
//! database up to its own [`SCHEMA_VERSION`] on start (on PostgreSQL under
//! an advisory lock, so replicas starting together migrate once), runs on
//! a newer database whose `compatible_from` it meets, and refuses any
//! other with a message saying which binary it needs.
//!
//! Migrations are additive (new tables, new nullable columns, new
//! indexes), so `compatible_from` stays at the previous version and
//! replicas of versions N and N+1 can run side by side during a rolling
//! upgrade. A migration that old binaries cannot tolerate raises
//! `compatible_from` to its own version, and then the upgrade is
//! stop-the-world (deploy/README.md, "Upgrading").

use super::StoreError;

/// One migration, in both dialects.
#[derive(Debug)]
pub struct Migration {
    pub version: i64,
    pub compatible_from: i64,
    pub sqlite: &'static str,
    pub postgres: &'static str,
}

/// Every migration, in order.
pub const MIGRATIONS: &[Migration] = &[
    Migration {
        version: 1,
        compatible_from: 1,
        sqlite: include_str!("sqlite/migrations/0001_initial.sql"),
        postgres: include_str!("postgres/migrations/0001_initial.sql"),
    },
    Migration {
        version: 2,
        compatible_from: 1,
        sqlite: include_str!("sqlite/migrations/0002_replicas.sql"),
        postgres: include_str!("postgres/migrations/0002_replicas.sql"),
    },
    Migration {
        version: 3,
        compatible_from: 2,
        sqlite: include_str!("sqlite/migrations/0003_worker_pools.sql"),
        postgres: include_str!("postgres/migrations/0003_worker_pools.sql"),
    },
    Migration {
        version: 4,
        compatible_from: 3,
        sqlite: include_str!("sqlite/migrations/0004_workers.sql"),
        postgres: include_str!("postgres/migrations/0004_workers.sql"),
    },
    Migration {
        version: 5,
        compatible_from: 4,
        sqlite: include_str!("sqlite/migrations/0005_attempts.sql"),
        postgres: include_str!("postgres/migrations/0005_attempts.sql"),
    },
    Migration {
        version: 6,
        compatible_from: 5,
        sqlite: include_str!("sqlite/migrations/0006_notifications.sql"),
        postgres: include_str!("postgres/migrations/0006_notifications.sql"),
    },
    Migration {
        version: 7,
        compatible_from: 6,
        sqlite: include_str!("sqlite/migrations/0007_dashboard.sql"),
        postgres: include_str!("postgres/migrations/0007_dashboard.sql"),
    },
    Migration {
        version: 8,
        compatible_from: 7,
        sqlite: include_str!("sqlite/migrations/0008_dashboard_times.sql"),
        postgres: include_str!("postgres/migrations/0008_dashboard_times.sql"),
    },
    Migration {
        version: 9,
        compatible_from: 8,
        sqlite: include_str!("sqlite/migrations/0009_lease_secrets.sql"),
        postgres: include_str!("postgres/migrations/0009_lease_secrets.sql"),
    },
    Migration {
        version: 10,
        compatible_from: 9,
        sqlite: include_str!("sqlite/migrations/0010_checks.sql"),
        postgres: include_str!("postgres/migrations/0010_checks.sql"),
    },
    Migration {
        version: 11,
        compatible_from: 10,
        sqlite: include_str!("sqlite/migrations/0011_credentials.sql"),
        postgres: include_str!("postgres/migrations/0011_credentials.sql"),
    },
    Migration {
        version: 12,
        compatible_from: 11,
        sqlite: include_str!("sqlite/migrations/0012_session_credentials.sql"),
        postgres: include_str!("postgres/migrations/0012_session_credentials.sql"),
    },
    Migration {
        version: 13,
        compatible_from: 12,
        sqlite: include_str!("sqlite/migrations/0013_job_counts.sql"),
        postgres: include_str!("postgres/migrations/0013_job_counts.sql"),
    },
];

/// The schema this binary works with: its last migration.
pub const SCHEMA_VERSION: i64 = MIGRATIONS[MIGRATIONS.len() - 1].version;

/// The table that records applied migrations (same text on both stores).
pub const VERSION_TABLE: &str = "CREATE TABLE IF NOT EXISTS dusk_schema (
    version BIGINT PRIMARY KEY,
    compatible_from BIGINT NOT NULL,
    applied_at DOUBLE PRECISION NOT NULL
)";

/// What a database at `version` (with `compatible_from`, 0 if new) needs
/// of this binary: the migrations to apply, or a refusal.
pub fn plan(
    store: &str,
    version: i64,
    compatible_from: i64,
) -> Result<Vec<&'static Migration>, StoreError> {
    if version > SCHEMA_VERSION {
        if compatible_from <= SCHEMA_VERSION {
            return Ok(Vec::new());
        }
        return Err(StoreError::Schema(format!(
            "the {store} database has schema version {version}, which needs a dusk-coordinator \
             of schema {compatible_from} or later; this binary has schema {SCHEMA_VERSION}: \
             upgrade dusk-coordinator"
        )));
    }
    Ok(MIGRATIONS.iter().filter(|m| m.version > version).collect())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_new_database_gets_every_migration() {
        let all = plan("sqlite", 0, 0).unwrap();
        assert_eq!(all.len(), MIGRATIONS.len());
        assert!(plan("sqlite", SCHEMA_VERSION, 1).unwrap().is_empty());
    }

    #[test]
    fn a_newer_database_is_used_when_it_tolerates_this_binary() {
        assert!(
            plan("postgres", SCHEMA_VERSION + 1, SCHEMA_VERSION)
                .unwrap()
                .is_empty()
        );
        let e = plan("postgres", SCHEMA_VERSION + 2, SCHEMA_VERSION + 1).unwrap_err();
        assert!(e.to_string().contains("upgrade dusk-coordinator"), "{e}");
    }

    #[test]
    fn versions_grow_and_stay_compatible_with_their_predecessor() {
        for pair in MIGRATIONS.windows(2) {
            assert_eq!(pair[1].version, pair[0].version + 1);
            assert!(pair[1].compatible_from <= pair[0].version);
        }
    }
}
