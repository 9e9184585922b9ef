//! The WebSocket side of the live view: accepts Foxglove clients, answers their
//! subscriptions and writes their outboxes to their sockets.
//!
//! Contract: a connection must ask for the `foxglove.websocket.v1` subprotocol (others are
//! refused in the handshake); each connection is its own task, so a slow or stalled client
//! holds up nobody else; malformed or unserved requests get a `status` answer; the server
//! stops when told, closing every connection.

use std::sync::Arc;

use futures_util::{SinkExt, StreamExt};
use tokio::net::{TcpListener, TcpStream};
use tokio::sync::watch;
use tokio_tungstenite::tungstenite::handshake::server::{ErrorResponse, Request, Response};
use tokio_tungstenite::tungstenite::http::{HeaderValue, StatusCode};
use tokio_tungstenite::tungstenite::Message;

use super::hub::{Client, Hub};
use super::protocol::{self, ClientMessage, StatusLevel, SUBPROTOCOL};

/// Accept clients until `stop` turns true.
pub async fn serve(listener: TcpListener, hub: Arc<Hub>, mut stop: watch::Receiver<bool>) {
    let mut connections = tokio::task::JoinSet::new();
    loop {
        tokio::select! {
            accepted = listener.accept() => match accepted {
                Ok((stream, peer)) => {
                    let _ = stream.set_nodelay(true);
                    let hub = hub.clone();
                    let stop = stop.clone();
                    connections.spawn(async move {
                        if let Err(e) = connection(stream, hub, stop).await {
                            tracing::info!("live view client {peer}: {e}");
                        }
                    });
                }
                Err(e) => tracing::warn!("live view: accept: {e}"),
            },
            _ = stop.changed() => break,
        }
    }
    // Each connection sees `stop` too and closes itself; any still open after a second is
    // ended.
    let closing = async { while connections.join_next().await.is_some() {} };
    let _ = tokio::time::timeout(std::time::Duration::from_secs(1), closing).await;
    connections.shutdown().await;
}

/// Confirm the Foxglove subprotocol, or refuse the handshake naming it.
#[allow(clippy::result_large_err)]
fn choose_subprotocol(
    request: &Request,
    mut response: Response,
) -> Result<Response, ErrorResponse> {
    let offered = request
        .headers()
        .get_all("sec-websocket-protocol")
        .iter()
        .filter_map(|v| v.to_str().ok())
        .flat_map(|v| v.split(','))
        .any(|p| p.trim() == SUBPROTOCOL);
    if !offered {
        let mut refusal = ErrorResponse::new(Some(format!(
            "flockd's live view speaks the {SUBPROTOCOL} WebSocket subprotocol only"
        )));
        *refusal.status_mut() = StatusCode::BAD_REQUEST;
        return Err(refusal);
    }
    response.headers_mut().insert(
        "sec-websocket-protocol",
        HeaderValue::from_static(SUBPROTOCOL),
    );
    Ok(response)
}

async fn connection(
    stream: TcpStream,
    hub: Arc<Hub>,
    mut stop: watch::Receiver<bool>,
) -> Result<(), tokio_tungstenite::tungstenite::Error> {
    let ws = tokio_tungstenite::accept_hdr_async(stream, choose_subprotocol).await?;
    let (mut sink, mut incoming) = ws.split();
    let client = hub.connect();
    let result = async {
        loop {
            tokio::select! {
                _ = client.wake.notified() => {
                    let out = client.take_outgoing();
                    let n = out.data.len();
                    for text in out.control {
                        sink.feed(Message::text(text)).await?;
                    }
                    for frame in out.data {
                        sink.feed(Message::binary(frame)).await?;
                    }
                    sink.flush().await?;
                    hub.count_sent(n);
                }
                message = incoming.next() => match message {
                    Some(Ok(Message::Text(text))) => answer(&hub, &client, text.as_str()),
                    Some(Ok(Message::Binary(_))) => client_status(
                        &client,
                        StatusLevel::Warning,
                        "flockd's live view takes no binary client messages (client publishing is not served)",
                    ),
                    Some(Ok(Message::Close(_))) | None => break,
                    Some(Ok(_)) => {}
                    Some(Err(e)) => return Err(e),
                },
                _ = stop.changed() => {
                    let _ = sink.send(Message::Close(None)).await;
                    break;
                }
            }
        }
        Ok(())
    }
    .await;
    hub.disconnect(&client);
    result
}

fn client_status(client: &Client, level: StatusLevel, message: &str) {
    client.push_status(protocol::status(level, message));
}

/// Serve one text request of `client`.
fn answer(hub: &Hub, client: &Client, text: &str) {
    match protocol::parse_client_message(text) {
        Ok(ClientMessage::Subscribe { subscriptions }) => {
            for s in subscriptions {
                if let Err(e) = hub.subscribe(client, s.id, s.channel_id) {
                    client_status(client, StatusLevel::Error, &e);
                }
            }
        }
        Ok(ClientMessage::Unsubscribe { subscription_ids }) => {
            hub.unsubscribe(client, &subscription_ids);
        }
        Err(e) => client_status(client, StatusLevel::Warning, &e),
    }
}
