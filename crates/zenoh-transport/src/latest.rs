//! A publisher whose newest message a queryable on the same key hands
//! out: the agent's plan (a new subscriber asks for the plan it may have
//! missed) and the coordinator's broadcast (an observer or a late agent
//! asks for the newest step).

use std::sync::{Arc, Mutex};

use swarm_ipc::PublishError;
use zenoh::pubsub::Publisher;
use zenoh::qos::CongestionControl;
use zenoh::query::Queryable;
use zenoh::{Session, Wait};

use crate::error::declare_err;
use crate::{RunKey, ZenohError, TAG_LEN};

/// The newest message put (payload, tag), shared with the query handler.
type Newest = Arc<Mutex<Option<(Vec<u8>, [u8; TAG_LEN])>>>;

/// A key's publisher and the newest message put on it.
pub(crate) struct Latest {
    key: String,
    newest: Newest,
    publisher: Publisher<'static>,
}

impl Latest {
    /// Declares on `key` a queryable that answers with the newest message
    /// put (nothing before the first), then the publisher (blocking on
    /// congestion, express). The queryable is returned apart: its owner
    /// keeps it for as long as it answers.
    pub(crate) fn declare(
        session: &Session,
        key: String,
    ) -> Result<(Latest, Queryable<()>), ZenohError> {
        let newest: Newest = Arc::new(Mutex::new(None));
        let queryable = {
            let (newest, k) = (newest.clone(), key.clone());
            session
                .declare_queryable(&key)
                .callback(move |q| {
                    let held = newest.lock().map(|g| g.clone()).unwrap_or(None);
                    if let Some((payload, tag)) = held {
                        let _ = q.reply(&k, payload).attachment(tag.to_vec()).wait();
                    }
                })
                .wait()
                .map_err(declare_err("a queryable", &key))?
        };
        let publisher = session
            .declare_publisher(key.clone())
            .congestion_control(CongestionControl::Block)
            .express(true)
            .wait()
            .map_err(declare_err("a publisher", &key))?;
        Ok((
            Latest {
                key,
                newest,
                publisher,
            },
            queryable,
        ))
    }

    /// Tags `payload` under the run's key, keeps it as the newest, and
    /// publishes it with its tag.
    pub(crate) fn put(&self, run_key: &RunKey, payload: Vec<u8>) -> Result<(), PublishError> {
        let tag = run_key.tag(&self.key, &payload);
        if let Ok(mut g) = self.newest.lock() {
            *g = Some((payload.clone(), tag));
        }
        self.publisher
            .put(payload)
            .attachment(tag.to_vec())
            .wait()
            .map_err(|e| PublishError::Send {
                service: self.key.clone(),
                cause: e.to_string(),
            })
    }
}
