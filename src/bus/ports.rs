//! Ports: a publisher with the notifier of its paired event service ([`Outlet`]), a subscriber
//! alone ([`Reader`]) or with the listener it sleeps on ([`Inlet`]), and a robot's doorbell
//! ([`Doorbell`], rung through a [`Bell`]).

use std::fmt::Debug;

use iceoryx2::port::listener::Listener;
use iceoryx2::port::notifier::Notifier;
use iceoryx2::port::publisher::Publisher;
use iceoryx2::port::subscriber::Subscriber;
use iceoryx2::port::update_connections::UpdateConnections;
use iceoryx2::port::{LoanError, SendError};
use iceoryx2::prelude::*;
use iceoryx2::service::port_factory::{event as event_factory, publish_subscribe};

use crate::protocol;

use super::{cause, port_error, service_name, BusError};

pub(super) fn notifier<S: iceoryx2::service::Service>(
    event: &event_factory::PortFactory<S>,
    name: &'static str,
) -> Result<Notifier<S>, BusError> {
    event
        .notifier_builder()
        .create()
        .map_err(|e| port_error(name, "notifier")(cause(e)))
}

pub(super) fn listener<S: iceoryx2::service::Service>(
    event: &event_factory::PortFactory<S>,
    name: &'static str,
) -> Result<Listener<S>, BusError> {
    event
        .listener_builder()
        .create()
        .map_err(|e| port_error(name, "listener")(cause(e)))
}

/// A publisher and the notifier that wakes the receivers after each send.
pub struct Outlet<
    S: iceoryx2::service::Service,
    P: Debug + IceoryxSend + ?Sized + 'static,
    H: Debug + ZeroCopySend,
> {
    name: &'static str,
    publisher: Publisher<S, P, H>,
    notifier: Option<Notifier<S>>,
}

impl<S, P, H> Outlet<S, P, H>
where
    S: iceoryx2::service::Service,
    P: Debug + IceoryxSend + ?Sized + 'static,
    H: Debug + ZeroCopySend + 'static,
{
    pub(super) fn new(
        name: &'static str,
        publisher: Publisher<S, P, H>,
        notifier: Option<Notifier<S>>,
    ) -> Result<Self, BusError> {
        Ok(Self {
            name,
            publisher,
            notifier,
        })
    }

    /// Connects subscribers that joined since the last call and delivers them this
    /// publisher's history. Long-lived publishers call it every cycle: without it a late
    /// joiner gets nothing until the next send.
    pub fn update_connections(&self) -> Result<(), BusError> {
        self.publisher
            .update_connections()
            .map_err(|e| self.send_error(cause(e)))
    }

    fn send_error(&self, source: super::Cause) -> BusError {
        BusError::Send {
            service: self.name.to_string(),
            source,
        }
    }

    /// Wakes every receiver.
    pub fn notify(&self) -> Result<(), BusError> {
        match &self.notifier {
            Some(notifier) => notifier
                .notify()
                .map(|_| ())
                .map_err(|e| self.send_error(cause(e))),
            None => Ok(()),
        }
    }
}

impl<S, T> Outlet<S, T, ()>
where
    S: iceoryx2::service::Service,
    T: Debug + ZeroCopySend + Copy + 'static,
{
    /// Sends one fixed-size message and wakes the receivers.
    pub fn send(&self, value: T) -> Result<(), BusError> {
        self.send_quietly(value)?;
        self.notify()
    }

    /// Sends without waking the receivers: they take it in when they next wake.
    pub fn send_quietly(&self, value: T) -> Result<(), BusError> {
        self.publisher
            .send_copy(value)
            .map(|_| ())
            .map_err(|e| self.send_error(cause(e)))
    }
}

impl<S, E, H> Outlet<S, [E], H>
where
    S: iceoryx2::service::Service,
    E: Debug + ZeroCopySend + Copy + 'static,
    H: Debug + ZeroCopySend + Copy + Default + 'static,
{
    /// Sends `header` and `items` as one sample and wakes the receivers. Fails when `items` is
    /// longer than the outlet's slice limit.
    pub fn send_slice(&self, header: H, items: &[E]) -> Result<(), BusError> {
        if self.offer_slice(header, items)? {
            self.notify()?;
        }
        Ok(())
    }

    /// Sends `header` and `items` without waking anyone: `Ok(false)` when the publisher's
    /// pool has no sample free (every one still in readers' hands; see
    /// [`protocol::HUB_POOL_SAMPLES`]), and the caller sends again later.
    pub fn offer_slice(&self, header: H, items: &[E]) -> Result<bool, BusError> {
        let mut sample = match self.publisher.loan_slice_uninit(items.len()) {
            Ok(sample) => sample,
            Err(LoanError::OutOfMemory) => return Ok(false),
            Err(e) => return Err(self.send_error(cause(e))),
        };
        *sample.user_header_mut() = header;
        match sample.write_from_slice(items).send() {
            Ok(_) => Ok(true),
            Err(SendError::LoanError(LoanError::OutOfMemory)) => Ok(false),
            Err(e) => Err(self.send_error(cause(e))),
        }
    }
}

/// A subscriber alone: a process that reads a service on its own schedule and is never woken
/// by it. Every publisher's notifier rings each listener of its event service, one system
/// call per listener, so a listener nobody sleeps on costs every sender.
pub struct Reader<
    S: iceoryx2::service::Service,
    P: Debug + IceoryxSend + ?Sized + 'static,
    H: Debug + ZeroCopySend,
> {
    name: &'static str,
    subscriber: Subscriber<S, P, H>,
}

impl<S, P, H> Reader<S, P, H>
where
    S: iceoryx2::service::Service,
    P: Debug + IceoryxSend + ?Sized + 'static,
    H: Debug + ZeroCopySend + 'static,
{
    pub(super) fn new(
        name: &'static str,
        service: &publish_subscribe::PortFactory<S, P, H>,
    ) -> Result<Self, BusError> {
        Ok(Self {
            name,
            subscriber: service
                .subscriber_builder()
                .create()
                .map_err(|e| port_error(name, "subscriber")(cause(e)))?,
        })
    }

    fn receive_error(&self, source: super::Cause) -> BusError {
        BusError::Receive {
            service: self.name.to_string(),
            source,
        }
    }

    /// Connects to publishers that joined since the last call, mapping their data segments,
    /// without taking anything off the queue.
    pub fn update_connections(&self) -> Result<(), BusError> {
        self.subscriber
            .update_connections()
            .map_err(|e| self.receive_error(cause(e)))
    }
}

impl<S, T> Reader<S, T, ()>
where
    S: iceoryx2::service::Service,
    T: Debug + ZeroCopySend + Copy + 'static,
{
    /// Hands every queued message to `f` with the id of the publisher that sent it (unique
    /// on the host: what the transport says of the sender), oldest first, until the queue is
    /// empty. Notifications coalesce, so a receiver drains on every wake-up.
    pub fn drain(&self, mut f: impl FnMut(u128, T)) -> Result<usize, BusError> {
        let mut count = 0;
        while let Some(sample) = self
            .subscriber
            .receive()
            .map_err(|e| self.receive_error(cause(e)))?
        {
            // Copied out and handed back before `f` runs, so that the publisher's pool has
            // it back at once.
            let (origin, value) = (sample.origin().value(), *sample.payload());
            drop(sample);
            f(origin, value);
            count += 1;
        }
        Ok(count)
    }
}

impl<S, E, H> Reader<S, [E], H>
where
    S: iceoryx2::service::Service,
    E: Debug + ZeroCopySend + Copy + 'static,
    H: Debug + ZeroCopySend + Copy + 'static,
{
    /// Hands every queued sample's header and items to `f`, in place, with the id of the
    /// publisher that sent it, oldest first.
    pub fn drain(&self, mut f: impl FnMut(u128, &H, &[E])) -> Result<usize, BusError> {
        let mut count = 0;
        while let Some(sample) = self
            .subscriber
            .receive()
            .map_err(|e| self.receive_error(cause(e)))?
        {
            f(
                sample.origin().value(),
                sample.user_header(),
                sample.payload(),
            );
            count += 1;
        }
        Ok(count)
    }
}

/// A subscriber and the listener of the paired event service: a [`Reader`] that can sleep
/// until a publisher signals new data (it dereferences to the reader for the draining).
pub struct Inlet<
    S: iceoryx2::service::Service,
    P: Debug + IceoryxSend + ?Sized + 'static,
    H: Debug + ZeroCopySend,
> {
    reader: Reader<S, P, H>,
    listener: Listener<S>,
}

impl<S, P, H> Inlet<S, P, H>
where
    S: iceoryx2::service::Service,
    P: Debug + IceoryxSend + ?Sized + 'static,
    H: Debug + ZeroCopySend + 'static,
{
    pub(super) fn new(reader: Reader<S, P, H>, listener: Listener<S>) -> Result<Self, BusError> {
        Ok(Self { reader, listener })
    }

    /// The listener to sleep on (see [`super::run_loop`]).
    pub fn listener(&self) -> &Listener<S> {
        &self.listener
    }
}

impl<S, P, H> std::ops::Deref for Inlet<S, P, H>
where
    S: iceoryx2::service::Service,
    P: Debug + IceoryxSend + ?Sized + 'static,
    H: Debug + ZeroCopySend + 'static,
{
    type Target = Reader<S, P, H>;

    fn deref(&self) -> &Reader<S, P, H> {
        &self.reader
    }
}

/// The doorbell service of robot `id`, with the limits every process opens it with.
/// Only its own robot creates it ([`doorbell`]); whoever rings it only opens it ([`bell`]):
/// a process killed in the middle of creating a service leaves it "hanging in creation" for
/// good, so a process that created others' doorbells and died at the wrong moment would make
/// their owners unable to start.
fn doorbell_builder<S: iceoryx2::service::Service>(
    node: &Node<S>,
    id: usize,
) -> Result<(String, iceoryx2::service::builder::event::Builder<S>), BusError> {
    let name = protocol::turn_service(id);
    let builder = node
        .service_builder(&service_name(&name)?)
        .event()
        .max_notifiers(protocol::EXTRA_NODES)
        .max_listeners(2)
        .max_nodes(protocol::EXTRA_NODES + 2);
    Ok((name, builder))
}

/// A robot's own doorbell: the simulator rings it when the robot's turn to plan comes, so
/// that each hop of the planning chain wakes one process.
pub struct Doorbell<S: iceoryx2::service::Service> {
    listener: Listener<S>,
    _service: event_factory::PortFactory<S>,
}

impl<S: iceoryx2::service::Service> Doorbell<S> {
    pub fn listener(&self) -> &Listener<S> {
        &self.listener
    }
}

pub(super) fn doorbell<S: iceoryx2::service::Service>(
    node: &Node<S>,
    id: usize,
) -> Result<Doorbell<S>, BusError> {
    let (name, builder) = doorbell_builder(node, id)?;
    let service = builder.open_or_create().map_err(|e| BusError::Service {
        service: name.clone(),
        source: cause(e),
    })?;
    let listener = service
        .listener_builder()
        .create()
        .map_err(|e| BusError::Port {
            service: name,
            port: "doorbell listener",
            source: cause(e),
        })?;
    Ok(Doorbell {
        listener,
        _service: service,
    })
}

/// Rings one robot's doorbell.
pub struct Bell<S: iceoryx2::service::Service> {
    name: String,
    notifier: Notifier<S>,
}

impl<S: iceoryx2::service::Service> Bell<S> {
    pub fn ring(&self) -> Result<(), BusError> {
        self.notifier
            .notify()
            .map(|_| ())
            .map_err(|e| BusError::Send {
                service: self.name.clone(),
                source: cause(e),
            })
    }
}

pub(super) fn bell<S: iceoryx2::service::Service>(
    node: &Node<S>,
    id: usize,
) -> Result<Option<Bell<S>>, BusError> {
    let (name, builder) = doorbell_builder(node, id)?;
    let service = match builder.open() {
        Ok(service) => service,
        Err(iceoryx2::service::builder::event::EventOpenError::DoesNotExist) => return Ok(None),
        Err(e) => {
            return Err(BusError::Service {
                service: name,
                source: cause(e),
            })
        }
    };
    let notifier = service
        .notifier_builder()
        .create()
        .map_err(|e| BusError::Port {
            service: name.clone(),
            port: "doorbell notifier",
            source: cause(e),
        })?;
    Ok(Some(Bell { name, notifier }))
}
