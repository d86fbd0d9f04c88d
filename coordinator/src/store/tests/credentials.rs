//! Named credentials ([`crate::store::credential`]), on both stores.

use super::*;
use crate::store::credential::{Added, CredentialKind};

on_both_stores!(a_name_has_one_live_credential_and_a_revoked_worker_stays_out);

async fn a_name_has_one_live_credential_and_a_revoked_worker_stays_out(db: Db) {
    let q = db.open().await;
    let (client, worker) = (CredentialKind::Client, CredentialKind::Worker);
    assert_eq!(
        q.add_credential(worker, "w", "h1", (1.0, true))
            .await
            .unwrap(),
        Added::Added
    );
    // One live credential a name and kind; the same name of the other
    // kind is another's.
    assert_eq!(
        q.add_credential(worker, "w", "h2", (2.0, true))
            .await
            .unwrap(),
        Added::Live
    );
    assert_eq!(
        q.add_credential(client, "w", "h3", (2.0, false))
            .await
            .unwrap(),
        Added::Added
    );
    let found = q.credential("h1").await.unwrap().unwrap();
    assert_eq!((found.kind, found.name.as_str()), (worker, "w"));
    assert_eq!(q.credential("h2").await.unwrap(), None);
    // Another replica knows it.
    assert!(db.open().await.credential("h1").await.unwrap().is_some());

    assert!(q.revoke_credential(worker, "w", 3.0).await.unwrap());
    assert!(!q.revoke_credential(worker, "w", 3.0).await.unwrap());
    assert_eq!(q.credential("h1").await.unwrap(), None);
    assert!(q.credential("h3").await.unwrap().is_some(), "undisturbed");
    // A revoked worker cannot register again; an operator may issue it
    // another.
    assert_eq!(
        q.add_credential(worker, "w", "h4", (4.0, true))
            .await
            .unwrap(),
        Added::Revoked
    );
    assert_eq!(
        q.add_credential(worker, "w", "h5", (5.0, false))
            .await
            .unwrap(),
        Added::Added
    );
    let all = q.credentials().await.unwrap();
    let names: Vec<_> = all
        .iter()
        .map(|c| (c.kind.as_str(), c.name.as_str(), c.revoked.is_some()))
        .collect();
    assert_eq!(
        names,
        [
            ("client", "w", false),
            ("worker", "w", true),
            ("worker", "w", false)
        ]
    );
}
